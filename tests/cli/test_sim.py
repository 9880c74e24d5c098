"""`hmmr-bullet sim`: the robot run end to end."""

import csv
import json
import math
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from hmmr_bullet import Scenario
from hmmr_bullet.cli import main
from hmmr_bullet.experiments.columns import SIM_COLUMNS

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def s_sim(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim")
    assert main(["sim", "s_shape", "--method", "calinon", "--workers", "2", "--out", str(out / "a")]) == 0
    return out


def test_sim_writes_finite_numbers_for_every_start(s_sim, scenario_dir):
    sc = Scenario.load(scenario_dir / "s_shape.toml")
    rows = list(csv.DictReader((s_sim / "a" / "sim.csv").open()))
    assert tuple(rows[0]) == SIM_COLUMNS
    assert [r["start"] for r in rows] == [s.name for s in sc.starts]
    for r in rows:
        for key in ("rms_expected_m", "rms_commanded_m", "max_error_m"):
            assert math.isfinite(float(r[key])), (key, r)
        assert int(r["ik_failures"]) == 0 and int(r["outside_box"]) == 0
        # tracking alone is far below the reproduction error the paper's Table 1 reports
        assert float(r["rms_commanded_m"]) <= 2e-3
        assert float(r["rms_commanded_m"]) < float(r["rms_expected_m"])
    meta = json.loads((s_sim / "a" / "sim.json").read_text())
    assert meta["mode"] == "physics" and meta["workspace"]["scale_m_per_unit"] == pytest.approx(0.12)
    assert [t["method"] for t in meta["table1"]] == ["calinon"]
    assert all(r["wall_time_s"] > 0 for r in meta["rows"])
    assert (s_sim / "a" / "sim.png").read_bytes()[:4] == b"\x89PNG"
    assert (s_sim / "a" / "reproduce.csv").exists()
    with open(s_sim / "a" / "trajectories" / "calinon__unbiased.csv", newline="") as f:
        header = next(csv.reader(f))
    assert header[0] == "t" and header[-6:] == ["ee_x", "ee_y", "ee_z", "expected_x", "expected_y", "expected_z"]


def test_sim_is_deterministic_and_its_worker_processes_change_nothing(s_sim):
    # the first run shared its three runs among 2 forked processes, this one runs them in one
    assert main(["sim", "s_shape", "--method", "calinon", "--workers", "1", "--out", str(s_sim / "b")]) == 0
    assert (s_sim / "a" / "sim.csv").read_bytes() == (s_sim / "b" / "sim.csv").read_bytes()
    for name in ("calinon__unbiased.csv", "calinon__unbiased.json"):
        assert (s_sim / "a" / "trajectories" / name).read_bytes() == (s_sim / "b" / "trajectories" / name).read_bytes()
    a, b = np.load(s_sim / "a" / "trajectories.npz"), np.load(s_sim / "b" / "trajectories.npz")
    assert sorted(a.files) == sorted(b.files)
    for key in a.files:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_sim_kinematic_mode_and_video(tmp_path, capsys, scenario_dir):
    # s_shape from its first start only: every frame is rendered on the CPU
    text = (scenario_dir / "s_shape.toml").read_text()
    cut = slice(text.index('[[starts]]\nname = "plus_biased"'), text.index("# the report runs this scenario"))
    (tmp_path / "s_one.toml").write_text(text[:cut.start] + text[cut.stop:])
    scenario = str(tmp_path / "s_one.toml")
    starts = [s.name for s in Scenario.load(scenario).starts]
    assert starts == ["unbiased"]
    gif = tmp_path / "run.gif"
    (tmp_path / "run-gmm.gif").write_bytes(b"an older clip")
    # another seed's reproduce in the folder: the sim's reproduce.* replace it, and say so
    assert main(["reproduce", scenario, "--method", "gmm", "--seed", "3", "--out", str(tmp_path / "k")]) == 0
    capsys.readouterr()
    assert main(["sim", scenario, "--method", "hmmr", "--method", "gmm", "--kinematic", "--video", str(gif),
                 "--out", str(tmp_path / "k")]) == 0
    said = capsys.readouterr().out
    assert f"note: replaced the clip {tmp_path / 'run-gmm.gif'}\n" in said  # hmmr's was new
    assert f"note: replaced the run of s_one.toml (gmm; seed 3) in {tmp_path / 'k'}\n" in said
    meta = json.loads((tmp_path / "k" / "sim.json").read_text())
    assert meta["mode"] == "kinematic"
    rows = meta["rows"]
    assert len(rows) == 2 and all(r["rms_commanded_m"] < 1e-4 for r in rows)
    import imageio.v3 as iio

    for method in ("hmmr", "gmm"):  # one clip per method, 10 frames per second of robot time
        clip = tmp_path / f"run-{method}.gif"
        assert clip.read_bytes()[:6] in (b"GIF89a", b"GIF87a")
        frames = iio.imread(clip)
        robot_time = 120 * meta["dt_s"]  # one start of 120 points
        assert abs(len(frames) - 10 * robot_time) <= 2, (len(frames), robot_time)  # +1 last frame of the run
    assert not gif.exists()
    # another run into the folder replaces the set, per-run files included, and says so
    capsys.readouterr()
    assert main(["sim", scenario, "--method", "calinon", "--kinematic", "--no-progress", "--out", str(tmp_path / "k")]) == 0
    assert (f"note: replacing the kinematic run of s_one.toml (seed 0) on baxter with hmmr, gmm in {tmp_path / 'k'} "
            f"by this kinematic run of s_one.toml (seed 0) on baxter with calinon") in capsys.readouterr().out
    runs = {p.stem for p in (tmp_path / "k" / "trajectories").iterdir()}
    assert runs == {f"calinon__{s}" for s in starts}


V_HMMR = ["sim", "v_shape", "--method", "hmmr", "--kinematic", "--no-progress", "--workers", "1"]


@pytest.fixture(scope="module")
def v_hmmr_set(tmp_path_factory):
    """The folder of ``V_HMMR``'s set, written once for the tests below; each works on a copy
    (a set holds no path of its folder)."""
    k = tmp_path_factory.mktemp("v_hmmr") / "k"
    assert main([*V_HMMR, "--out", str(k)]) == 0
    return k


def test_sim_figures_are_part_of_the_swapped_set(tmp_path, monkeypatch, v_hmmr_set):
    """The set is swapped in once its figures are written: a figure still being drawn in the
    forked figure process is waited for (the new sim.png is in the folder when the command
    ends); a run interrupted while it draws leaves the old set whole, figures included."""
    import time

    from hmmr_bullet.output import figures

    k = tmp_path / "k"
    shutil.copytree(v_hmmr_set, k)
    args = [*V_HMMR, "--out", str(k)]
    first = (k / "sim.png").read_bytes()
    real = figures.sim_figure

    def slow(*a):  # in the forked figure process: still drawing when the other files are written
        time.sleep(0.5)
        return real(*a)

    monkeypatch.setattr(figures, "sim_figure", slow)
    assert main(args[:3] + ["gmm"] + args[4:-3] + ["2"] + args[-2:]) == 0  # another method, 2 workers
    assert (k / "sim.png").read_bytes() not in (b"", first)
    assert json.loads((k / "sim.json").read_text())["methods"] == ["gmm"]
    names = sorted(p.relative_to(k) for p in k.rglob("*"))
    old = {n: (k / n).read_bytes() for n in names if (k / n).is_file()}

    def interrupted(*a):
        raise KeyboardInterrupt

    monkeypatch.setattr(figures, "sim_figure", interrupted)
    assert main(args) == 130  # hmmr again, in this process: every file would change
    assert sorted(p.relative_to(k) for p in k.rglob("*")) == names  # nothing staged is left behind
    assert {n: (k / n).read_bytes() for n in old} == old


def test_sim_gui_without_display_is_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["sim", "v_shape", "--method", "hmmr", "--gui", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "gui=True" not in err
    assert "--gui opens the PyBullet window: it needs a display, and DISPLAY is not set" in err


def test_an_x_server_that_does_not_answer_is_one_line_before_any_work(monkeypatch, capsys, tmp_path):
    """PyBullet itself, failing to reach the X server, ended the process (exit 1) after the fit."""
    for module in ("sim", "teach"):
        monkeypatch.setattr(f"hmmr_bullet.cli.{module}.display_problem",
                            lambda: "it cannot reach the X server of DISPLAY=:7")
    assert main(["sim", "v_shape", "--gui", "--out", str(tmp_path / "s")]) == 2
    assert main(["teach", "--out", str(tmp_path / "t")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == ["hmmr-bullet: error: --gui opens the PyBullet window: it cannot reach the X server of "
                   "DISPLAY=:7: run without --gui (headless), or under xvfb-run",
                   "hmmr-bullet: error: teach without --guide opens the PyBullet window: it cannot reach the X "
                   "server of DISPLAY=:7: give --guide PATH.csv (headless), or run under a display"]
    assert not (tmp_path / "s").exists() and not (tmp_path / "t").exists()


def test_sim_closed_loop_on_another_arm(tmp_path, capsys):
    assert main(["sim", "v_shape", "--method", "hmmr", "--closed-loop", "--robot", "panda", "--kinematic",
                 "--workers", "1", "--out", str(tmp_path / "v")]) == 0
    out = capsys.readouterr().out
    with open(tmp_path / "v" / "sim.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows and {r["loop"] for r in rows} == {"closed"} and "closed" in out
    assert all(float(r["rms_expected_m"]) < 0.05 for r in rows)  # the policy drove the arm along its type


@pytest.mark.parametrize("value, words", [
    ("1,2,3", "expected AT,FX,FY,FZ,DURATION"), ("1,0,40,0,x", "expected AT,FX,FY,FZ,DURATION"),
    ("1,0,1200,0,0.3", "push force: 1200 N is more than 1000 N"), ("1,0,40,0,0", "push duration"),
    ("-1,0,40,0,0.3", "push at"), ("nan,0,40,0,0.3", "push at"), ("1,inf,0,0,0.3", "push force")])
def test_sim_bad_push_is_one_line_and_exit_2(tmp_path, capsys, value, words):
    with pytest.raises(SystemExit) as e:  # argparse's own errors
        main(["sim", "v_shape", "--method", "hmmr", f"--push={value}", "--out", str(tmp_path)])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err and "--push" in err


@pytest.mark.parametrize("video, words", [("run.avi", "expected a .gif or .mp4 file name"),
                                          ("nope/run.gif", "directory nope does not exist"),
                                          # these two failed after the fit and the arm's runs
                                          ("afile/run.gif", "cannot write (afile is a file, not a folder)"),
                                          ("shut/run.gif", "cannot write (no permission to write into shut)"),
                                          # the clip written is run-hmmr.gif
                                          ("run.gif", "cannot write (run-hmmr.gif is a folder)")])
def test_a_video_that_cannot_be_written_is_refused_before_the_fit(unwritable, capsys, monkeypatch, video, words):
    (unwritable / "run-hmmr.gif").mkdir()
    monkeypatch.setattr("hmmr_bullet.experiments.sim.run_reproduce", lambda *a, **k: pytest.fail("fitted first"))
    assert main(["sim", "v_shape", "--method", "hmmr", "--video", video, "--out", "k"]) == 2
    assert capsys.readouterr().err == f"hmmr-bullet: error: --video {video}: {words}\n"


def test_sim_push_after_the_run_or_on_a_kinematic_arm_is_one_line(tmp_path, capsys):
    # v_shape: 120 points 0.04 s apart, 4.76 s runs on the robot
    for flags, words in [(["--push", "4.5,0,40,0,0.3"], "ends at 4.8 s, after the run (4.76 s long)"),
                         (["--push", "0.5,0,40,0,0.3", "--kinematic"], "pushes need physics"),
                         # the joints are reset to the IK answer: the motors were ignored, and recorded
                         (["--control", "impedance", "--kinematic"], "--control impedance sets the motors of a "
                                                                     "physics run: drop --kinematic")]:
        assert main(["sim", "v_shape", "--method", "hmmr", *flags, "--out", str(tmp_path / "v")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and words in err, err


def test_sim_pushes_the_compliant_arm_and_the_rigid_one_does_not_yield(tmp_path, capsys):
    rows = {}
    for control in ("impedance", "position"):
        assert main(["sim", "v_shape", "--method", "hmmr", "--push", "1,0,40,0,0.3", "--push", "2,0,0,-30,0.2",
                     "--control", control, "--workers", "1", "--out", str(tmp_path / control)]) == 0
        out = capsys.readouterr().out
        assert f"physics ({control} control)" in out
        assert "push (0, 40, 0) N at 1 s for 0.3 s; push (0, 0, -30) N at 2 s for 0.2 s" in out
        with open(tmp_path / control / "sim.csv", newline="") as f:
            rows[control] = list(csv.DictReader(f))
    # tracking RMS over the run: the compliant arm knocked 2 cm off its path (5 mm RMS), the
    # rigid one at its microns
    assert all(float(r["rms_commanded_m"]) > 2e-3 for r in rows["impedance"])
    assert all(float(r["rms_commanded_m"]) < 1e-4 for r in rows["position"])


def test_sim_open_loop_defaults_to_the_rigid_motors(s_sim, capsys):
    """The open-loop default runs as before: position control, no push (the run of the
    module's fixture), and ``--control position`` is the same run to the byte."""
    assert main(["sim", "s_shape", "--method", "calinon", "--control", "position", "--workers", "1",
                 "--out", str(s_sim / "p")]) == 0
    assert "physics (position control)" in capsys.readouterr().out
    a, b = np.load(s_sim / "a" / "trajectories.npz"), np.load(s_sim / "p" / "trajectories.npz")
    for key in a.files:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_a_model_run_into_a_scenario_runs_folder_replaces_the_whole_set_and_says_so(tmp_path, capsys, v_hmmr_set):
    from hmmr_bullet import TrajectoryModel

    k = tmp_path / "k"
    shutil.copytree(v_hmmr_set, k)
    assert {"reproduce.csv", "reproduce.json", "reproduce.png"} <= set(os.listdir(k))
    t = np.linspace(0, 1, 40)
    TrajectoryModel(3, random_state=0).fit([np.column_stack([t, t ** 2])], dt=0.025).save(tmp_path / "m.npz")
    capsys.readouterr()
    assert main(["sim", "--model", str(tmp_path / "m.npz"), "--start", "0", "0", "--method", "gmm", "--kinematic",
                 "--no-progress", "--workers", "1", "--out", str(k)]) == 0
    shown = capsys.readouterr().out
    assert f"removed reproduce.csv, reproduce.json, reproduce.png from {k}: they are not this run's" in shown
    assert sorted(os.listdir(k)) == ["sim.csv", "sim.json", "sim.png", "trajectories", "trajectories.npz"]
    assert sorted(os.listdir(k / "trajectories")) == ["gmm__start0.csv", "gmm__start0.json"]


def test_a_path_step_shorter_than_a_physics_step_is_one_line(tmp_path, capsys):
    """At time scale 0.01 a V point lasts 0.1 ms, under one 1/240 s physics step: the arm
    would take longer than the run's own time stamps say, so the run is refused before the fit."""
    assert main(["sim", "v_shape", "--method", "hmmr", "--time-scale", "0.01", "--no-progress",
                 "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "path step of 0.1 ms (time scale 0.01) is shorter than a physics step" in err
    assert "give --time-scale (or [robot] time_scale) 0.417 or more" in err and not list(tmp_path.iterdir())


def test_targets_missed_in_pushed_or_closed_loop_runs_name_those_causes_first():
    """A push, or the closed loop following an arm that drifts, put the arm out of reach: the
    message blamed the box alone."""
    from types import SimpleNamespace

    from hmmr_bullet.cli.sim import check_reached
    from hmmr_bullet.errors import RobotError

    def result(pushes, closed_loop):
        plan = SimpleNamespace(pushes=pushes, closed_loop=closed_loop, path=np.array([[2.0, 1.0]]))
        return SimpleNamespace(rows=[{"ik_failures": 3, "method": "hmmr", "start": "a"}], runs=[SimpleNamespace(plan=plan)])

    with pytest.raises(RobotError, match=r"look at the closed loop following an arm that drifts: a higher \[robot\] "
                                         r"sim_rate; or the pushes \(--push, \[\[push\]\]\): smaller or shorter ones; "
                                         r"or paths that leave the arm's reach"):
        check_reached(result(("a push",), ("model", {})), Path("out"))
    with pytest.raises(RobotError, match=r"\(e\.g\. hmmr from a \(2, 1\): 3\); look at paths that leave"):
        check_reached(result((), None), Path("out"))
    check_reached(SimpleNamespace(rows=[{"ik_failures": 0}], runs=[None]), Path("out"))  # nothing missed: no error
