"""End to end: `hmmr-bullet reproduce` writes its files, deterministically."""

import csv
import json

import pytest

from hmmr_bullet import METHODS
from hmmr_bullet.cli import main
from hmmr_bullet.experiments.columns import REPRODUCE_COLUMNS


@pytest.fixture(scope="module")
def v_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("v")
    assert main(["reproduce", "v_shape", "--out", str(out / "a")]) == 0
    return out


def test_reproduce_writes_csv_json_png(v_out, scenario_dir):
    a = v_out / "a"
    rows = list(csv.DictReader((a / "reproduce.csv").open()))
    assert tuple(rows[0]) == REPRODUCE_COLUMNS
    assert len(rows) == 5 * len(METHODS)  # five starts x every method
    assert {r["method"] for r in rows} == set(METHODS) >= {"gmm", "calinon", "hmmr", "hmmr_fwdstar", "hmmr_eq3",
                                                         "hmmr_maxproduct", "bcf"}
    for r in rows:
        assert float(r["m1"]) >= 0 and float(r["m2"]) <= float(r["m1"]) + 1e-9  # DTW can only help
    meta = json.loads((a / "reproduce.json").read_text())
    assert meta["seed"] == 0 and meta["scenario"]["scenario"]["name"] == "v_shape"
    assert meta["versions"]["hmmlearn"] and "git_revision" in meta
    assert meta["fit"]["n_iter"] >= 1 and meta["timings"]["m4_fit_s"] > 0
    assert len(meta["rows"]) == len(rows)
    png = (a / "reproduce.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000


def test_same_seed_gives_an_identical_csv(v_out):
    assert main(["reproduce", "v_shape", "--out", str(v_out / "b")]) == 0
    assert (v_out / "a" / "reproduce.csv").read_bytes() == (v_out / "b" / "reproduce.csv").read_bytes()


def test_other_seed_and_method_selection(v_out):
    assert main(["reproduce", "v_shape", "--seed", "3", "--method", "hmmr", "--method", "bcf",
                 "--out", str(v_out / "c")]) == 0
    rows = list(csv.DictReader((v_out / "c" / "reproduce.csv").open()))
    assert {r["method"] for r in rows} == {"hmmr", "bcf"} and len(rows) == 10
    assert (v_out / "c" / "reproduce.csv").read_bytes() != (v_out / "a" / "reproduce.csv").read_bytes()


def test_help_lists_commands(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert "reproduce" in out and "sim" in out


def test_compare_summarises_over_seeds(tmp_path):
    assert main(["compare", "v_shape", "--seeds", "2", "--method", "hmmr", "--out", str(tmp_path)]) == 0
    rows = list(csv.DictReader((tmp_path / "compare.csv").open()))
    assert {r["seed"] for r in rows} == {"0", "1"} and len(rows) == 10
    summary = list(csv.DictReader((tmp_path / "compare_summary.csv").open()))
    assert len(summary) == 5 and all(r["n_seeds"] == "2" for r in summary)
    for s in summary:
        mine = [r for r in rows if r["start"] == s["start"]]
        want = sum(r["success"] == "true" for r in mine) / 2
        assert float(s["success_rate"]) == want


def test_another_run_into_a_folder_says_what_it_replaced(tmp_path, capsys):
    """The same run again replaces its files without a word; another run, or files no run of
    ours wrote, are named (a table's set swaps figures/ whole: a user's file there goes)."""
    compare = ["compare", "s_shape", "--method", "gmm", "--no-progress", "--out", str(tmp_path / "c")]
    for argv, said in ((compare + ["--seeds", "1"], None), (compare + ["--seeds", "1"], None),
                       (compare + ["--seeds", "2"], f"note: replaced the run of s_shape.toml (gmm; seed 0) in "
                                                    f"{tmp_path / 'c'}\n")):
        capsys.readouterr()
        assert main(argv) == 0
        out = capsys.readouterr().out
        assert (said in out) if said else "replaced" not in out, out
    mine = tmp_path / "t"
    (mine / "figures").mkdir(parents=True)
    (mine / "REPORT.md").write_text("# my notes\n")
    (mine / "figures" / "fig1_mine.png").write_bytes(b"mine")
    table = ["table", "--scenario", "s_shape", "--method", "gmm", "--seeds", "1", "--grid", "0", "--sim", "off",
             "--workers", "1", "--no-progress", "--out", str(mine)]
    capsys.readouterr()
    assert main(table) == 0
    assert (f"note: replaced the files in {mine} that this command writes; they were no run's of this version "
            "(no readable report.json beside them)") in capsys.readouterr().out
    assert not (mine / "figures" / "fig1_mine.png").exists()  # figures/ is the table's, and said so
    assert main(table) == 0 and "replaced" not in capsys.readouterr().out
    table[table.index("--seeds") + 1] = "2"
    assert main(table) == 0
    assert f"note: replaced the run of s_shape.toml (gmm; seed 0) in {mine}\n" in capsys.readouterr().out


def test_sweep_finds_where_the_type_changes(tmp_path, scenario_dir):
    text = (scenario_dir / "v_shape.toml").read_text().replace("step = 0.01", "step = 0.05")
    path = tmp_path / "v_coarse.toml"
    path.write_text(text)
    assert main(["sweep", str(path), "--seeds", "2", "--method", "calinon", "--out", str(tmp_path / "o")]) == 0
    rows = list(csv.DictReader((tmp_path / "o" / "sweep.csv").open()))
    assert len(rows) == 2 and {r["method"] for r in rows} == {"calinon"}
    for r in rows:
        # left arm from the far left, right arm from the far right (measured on every seed)
        assert r["low_type"] == "left" and r["high_type"] == "right"
        assert 1.5 < float(r["switch_at"]) < 2.5 and int(r["n_changes"]) >= 1
    meta = json.loads((tmp_path / "o" / "sweep.json").read_text())
    assert meta["summary"][0]["n_split"] == 2


def test_sweep_needs_a_sweep_table(capsys):
    assert main(["sweep", "s_shape", "--seeds", "1"]) == 2
    assert "no [sweep] table" in capsys.readouterr().err


def test_the_console_script_exits_with_main_s_code_and_loses_no_output(tmp_path):
    """`run` (the hmmr-bullet script, `python -m hmmr_bullet`) skips the interpreter's teardown
    with os._exit: everything printed to a pipe must still arrive, and the exit code is main's."""
    import os
    import subprocess
    import sys

    from hmmr_bullet.scenario import shipped_scenarios

    # block-buffered stdout, as on a user's machine (PYTHONUNBUFFERED would hide a missing flush)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    ok = subprocess.run([sys.executable, "-m", "hmmr_bullet", "list"], capture_output=True, text=True, cwd=tmp_path,
                        env=env)
    assert ok.returncode == 0, ok.stderr
    names = [line.split()[0] for line in ok.stdout.splitlines() if line.strip()]
    assert names == [s.stem for s in shipped_scenarios()]
    bad = subprocess.run([sys.executable, "-m", "hmmr_bullet", "reproduce", "no_such_scenario"],
                         capture_output=True, text=True, cwd=tmp_path, env=env)
    assert bad.returncode == 2
    assert bad.stderr.strip().splitlines() == [bad.stderr.strip()] and "no_such_scenario" in bad.stderr


INTERRUPTED_IN_EXEC = """
import sys
from hmmr_bullet import cli
def interrupted(args):  # a Ctrl-C that lands in code numba or dataclasses built with exec()
    exec("raise KeyboardInterrupt")
cli.command = lambda args: interrupted
sys.exit(cli.main(["list"]))
"""


def test_an_interruption_inside_exec_d_code_still_exits_130_under_python_m(tmp_path):
    """Under `python -m`, CPython would end the process by SIGINT (-2) after such an
    interruption, whatever code the CLI returned; the CLI clears that and exits 130."""
    import subprocess
    import sys

    (tmp_path / "interrupted_in_exec.py").write_text(INTERRUPTED_IN_EXEC)
    out = subprocess.run([sys.executable, "-m", "interrupted_in_exec"], capture_output=True, text=True, cwd=tmp_path)
    assert (out.returncode, out.stderr) == (130, "hmmr-bullet: interrupted\n")


SIGNALLED_IN_AN_IMPORT = """
import os, signal, sys, time
from hmmr_bullet import cli
def slow_to_import(args):
    import a_library  # noqa: F401  (it is signalled while it initialises)
    time.sleep(30)  # the interruption comes here, once the import is done
cli.command = lambda args: slow_to_import
sys.exit(cli.main(["list"]))
"""
A_LIBRARY = """
import os, pathlib, signal, time
for _ in range({times}):
    os.kill(os.getpid(), signal.{sig})
    time.sleep(0.3)  # more work after the signal
pathlib.Path("initialised").touch()
"""


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_a_signal_during_an_import_is_taken_once_the_import_is_done(tmp_path, sig):
    """A KeyboardInterrupt raised inside a library's initialisation would come out as that
    library's ImportError (a traceback) or leave it half set up: the CLI takes it after."""
    import subprocess
    import sys

    (tmp_path / "signalled.py").write_text(SIGNALLED_IN_AN_IMPORT)
    (tmp_path / "a_library.py").write_text(A_LIBRARY.format(sig=sig, times=1))
    out = subprocess.run([sys.executable, "-m", "signalled"], capture_output=True, text=True, cwd=tmp_path,
                         timeout=20)
    assert (out.returncode, out.stderr) == (130, "hmmr-bullet: interrupted\n")
    assert (tmp_path / "initialised").exists()


def test_a_second_signal_during_an_import_interrupts_at_once(tmp_path):
    """An import that does not end (a hung file system) can still be interrupted: Ctrl-C twice."""
    import subprocess
    import sys

    (tmp_path / "signalled.py").write_text(SIGNALLED_IN_AN_IMPORT)
    (tmp_path / "a_library.py").write_text(A_LIBRARY.format(sig="SIGINT", times=2))
    out = subprocess.run([sys.executable, "-m", "signalled"], capture_output=True, text=True, cwd=tmp_path,
                         timeout=20)
    assert (out.returncode, out.stderr) == (130, "hmmr-bullet: interrupted\n")
    assert not (tmp_path / "initialised").exists()


def test_main_gives_the_signal_handlers_back(monkeypatch):
    import signal

    from hmmr_bullet import cli
    from hmmr_bullet.processes import INTERRUPT_SIGNALS

    before = {s: signal.getsignal(s) for s in INTERRUPT_SIGNALS}
    seen = {}

    def peek(args):
        seen.update({s: signal.getsignal(s) for s in INTERRUPT_SIGNALS})
        return 0

    monkeypatch.setattr(cli, "command", lambda args: peek)
    assert cli.main(["list"]) == 0
    assert set(seen.values()) == {cli._interrupt}
    assert {s: signal.getsignal(s) for s in INTERRUPT_SIGNALS} == before


@pytest.fixture(scope="module")
def v_model(tmp_path_factory, fitted):
    """A V-shape model saved as `hmmr-bullet fit` saves one."""
    _, _, model = fitted("v_shape")
    return model.save(tmp_path_factory.mktemp("model") / "v.npz")


@pytest.mark.parametrize("command", ["reproduce", "sim"])
@pytest.mark.parametrize("argv, message", [
    # one check for both commands (their wordings differed before)
    (["--model", "{model}"], "--model needs --start X Y [Z], a start point"),
    (["--model", "{model}", "--start", "2", "1", "3"], "--start 2 1 3: 3 coordinates, but {model} is a 2-D model"),
    (["--model", "{model}", "--start", "2", "1", "--seed", "3"],
     "--seed has no effect with --model (the model is already fitted)"),
    (["v_shape", "--model", "{model}"], "{command} needs exactly one of a scenario or --model FILE"),
    (["v_shape", "--start", "2", "1"], "--start, --steps{demos} go with --model; a scenario brings its own"),
])
def test_reproduce_and_sim_check_a_model_run_alike(v_model, capsys, command, argv, message):
    assert main([command, *(a.format(model=v_model) for a in argv)]) == 2
    demos = " and --demos" if command == "reproduce" else ""
    want = message.format(model=v_model, command=command, demos=demos)
    if command == "sim":
        want = want.replace("--start, --steps", "--start and --steps")
    err = capsys.readouterr().err
    assert err == f"hmmr-bullet: error: {want}\n", err


def test_a_method_given_twice_runs_once(tmp_path):
    assert main(["reproduce", "v_shape", "--method", "hmmr", "--method", "gmm", "--method", "hmmr",
                 "--out", str(tmp_path)]) == 0
    rows = list(csv.DictReader((tmp_path / "reproduce.csv").open()))
    assert [r["method"] for r in rows] == ["hmmr"] * 5 + ["gmm"] * 5  # in the order first given


def test_a_command_loads_only_what_it_needs(fresh_python):
    """The CLI imports a command's module when the command runs: listing the arms or a bad
    scenario name loads neither matplotlib nor the report's statistics (scipy.stats)."""
    code = ("import sys\n"
            "from hmmr_bullet.cli import main\n"
            "assert main(['robots']) == 0\n"
            "assert main(['reproduce', 'no_such_scenario']) == 2\n"
            "heavy = ('matplotlib', 'scipy.stats', 'hmmlearn', 'hmmr_bullet.output.report', 'hmmr_bullet.cli.table')\n"
            "print(sorted(m for m in heavy if m in sys.modules))\n")
    assert fresh_python(code, timeout=120).strip().splitlines()[-1] == "[]"


def test_fit_names_a_held_axis_and_the_step_it_integrates_with(tmp_path, capsys):
    from hmmr_bullet.data.recordings import RecordingOptions, recordings

    d = recordings(RecordingOptions(quantum=0.001, seed=0))  # a V in y-z, x held within each recording
    folder = tmp_path / "demos"
    folder.mkdir()
    for n, (x, label) in enumerate(zip(d.positions, d.labels)):
        with open(folder / f"rec{n}.csv", "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["t", "x", "y", "z", "type"])
            w.writerows([[k * d.dt, *p, d.type_names[label]] for k, p in enumerate(x)])
    assert main(["fit", "--demos", str(folder), "--out", str(tmp_path / "m.npz"), "--n-states", "8"]) == 0
    out = capsys.readouterr().out
    assert "note: the recordings barely move along x (at most 5% of their motion's spread): learned as held" in out
    assert "y along" not in out and "along z" not in out  # the moving axes are not named
    assert f"dt {d.dt:.4g} s" in out and "reproductions integrate with that step (stable below 0.1 s" in out
    assert "replaced" not in out
    # a second fit into the file says it replaced it; a folder as --out is refused before the fit
    assert main(["fit", "--demos", str(folder), "--out", str(tmp_path / "m.npz"), "--n-states", "8"]) == 0
    assert f"note: replaced the file that was at {tmp_path / 'm.npz'}\n" in capsys.readouterr().out
    assert main(["fit", "--demos", str(folder), "--out", str(tmp_path), "--n-states", "8"]) == 2
    assert capsys.readouterr().err == (f"hmmr-bullet: error: --out {tmp_path}: a folder; give the model's file, "
                                       f"e.g. {tmp_path / 'model.npz'}\n")


@pytest.mark.parametrize("out, reason", [("afile/m.npz", "afile is a file, not a folder"),
                                         ("gone/m.npz", "gone is a broken link, not a folder"),
                                         ("shut/sub/m.npz", "no permission to write into shut")])
def test_fit_into_a_place_it_cannot_write_is_refused_before_the_fit(unwritable, capsys, monkeypatch, out, reason):
    """Both were refused only after the fit, which may take minutes."""
    monkeypatch.setattr("hmmr_bullet.cli.reproduce.fit_files", lambda *a, **k: pytest.fail("fitted first"))
    assert main(["fit", "--demos", "nowhere", "--out", out]) == 2
    assert capsys.readouterr().err == f"hmmr-bullet: error: {out}: cannot write ({reason})\n"


def test_a_run_stopped_on_the_bound_is_a_note(capsys):
    from hmmr_bullet.cli.common import note_bound

    note_bound([{"method": "hmmr", "start": "s0", "bound_steps": 0}], "sim.csv")
    assert capsys.readouterr().out == ""
    note_bound([{"method": "hmmr", "start": "s0", "bound_steps": 0}, {"method": "bcf", "start": "s1", "bound_steps": 7},
                {"method": "gmm", "start": "s1", "bound_steps": 3}], "sim.csv")
    out = capsys.readouterr().out
    assert out.startswith("note: 2 run(s) were stopped at the bound") and "for 10 steps in all (e.g. bcf from s1; " \
        "bound_steps in sim.csv)" in out
