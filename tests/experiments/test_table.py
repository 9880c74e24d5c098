"""`hmmr-bullet table`: a small version of the whole report (the session's `small_run` fixture)."""

import csv
import json
import math
import re
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from hmmr_bullet.experiments.table import run_table

pytestmark = pytest.mark.slow


def _csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_results_do_not_depend_on_the_number_of_workers(worker_tables, same_table_files):
    (res, one), (_, two) = worker_tables[1], worker_tables[2]
    same_table_files(one, two)
    assert {"runs.csv", "comparison.csv", "sweep.csv", "decision.csv", "decision_summary.csv", "sim.csv",
            "decision_maps.csv", "REPORT.md", "report.json"} <= {p.name for p in one.iterdir()}
    # every kind of job was there to compare: a line-only one, a decision map, a crossing, the arm
    assert res.maps and res.crossings and res.sim and len(res.sweep) > len(res.fits)
    # and what only the figures read, which the files above leave out
    other = worker_tables[2][0]
    assert res.first.keys() == other.first.keys() and res.sweep_types.keys() == other.sweep_types.keys()
    for name, first in res.first.items():
        for m, r in first.rollouts.items():
            assert np.array_equal(r.x, other.first[name].rollouts[m].x), (name, m)
    for name, types in res.sweep_types.items():
        assert all(np.array_equal(t, other.sweep_types[name][m]) for m, t in types.items()), name
    assert all(np.array_equal(a["x"], b["x"]) for a, b in zip(res.crossings, other.crossings, strict=True))
    assert [r.row() for r in res.sim_runs] == [r.row() for r in other.sim_runs] and res.sim_runs


def test_report_has_every_section_and_its_figures(small_run):
    res, out = small_run
    text = (out / "REPORT.md").read_text()
    for heading in ("## Where we agree with the paper", "## 1. Comparison per scenario", "### v_shape",
                    "### s_shape", "### m_shape", "## 2. Baxter end-effector RMS",
                    "## 3. Switch points and decision accuracy", "### v_shape",
                    "#### Decision accuracy (v_shape)",
                    "## 4. Crossing failure", "## 5. Overcommitting", "## 6. m_shape with two HMMs",
                    "## 7. Readings of Eq. 3", "## 9. Fits"):  # numbered as in a table that pushes the arm
        assert heading in text, heading
    # a kinematic table pushes nothing: the report says so and names only the files beside it
    assert "## 8." not in text and "No pushes (section 8 runs with `--sim physics` and without `--no-perturbation`" in text
    named = re.search(r"Every number below is in (.*) beside this file", text).group(1)
    assert sorted(re.findall(r"`([^`]+\.csv)`", named)) == sorted(p.name for p in out.glob("*.csv"))
    # every verdict names its outcome
    verdicts = [line for line in text.splitlines() if line.startswith("- **")]
    assert len(verdicts) >= 5
    assert all(re.search(r"\*\*(agrees|differs|does not confirm|not testable)", v) for v in verdicts), verdicts
    images = re.findall(r"!\[[^]]*\]\(([^)]+)\)", text)
    assert {"figures/v_shape_switch_point.png", "figures/v_shape_switch_gap.png", "figures/overcommit.png",
            "figures/v_shape_decision_map.png",
            "figures/m_shape_decision_map.png", "figures/s_shape_reproduce.png"} <= set(images)
    for img in images:
        assert (out / img).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", img
    assert "nan" not in text.lower() and "inf " not in text


def test_every_value_is_finite_and_in_range(small_run, small_table):
    res, out = small_run
    runs = _csv(out / "runs.csv")
    # 3 scenarios x 2 seeds x every method x their starts, plus m_shape again with two HMMs
    M = len(small_table.methods)
    n_starts = {sc.name: len(sc.starts) for sc in res.scenarios}
    assert len(runs) == 2 * M * (sum(n_starts.values()) + n_starts["m_shape"])
    for r in runs:
        for k in ("m1", "m2", "m3", "completion", "overcommit"):
            assert math.isfinite(float(r[k])) and float(r[k]) >= 0, (k, r)
        assert r["success"] in ("true", "false") and r["switched"] in ("true", "false")
        assert r["decision_time"] == "" or 0 <= int(r["decision_time"]) < 120  # within the T = 120 steps
    for r in _csv(out / "comparison.csv"):
        assert 0 <= float(r["success_rate"]) <= 1 and 0 <= float(r["switch_rate"]) <= 1
        assert float(r["m1_mean"]) >= 0 and float(r["m1_std"]) >= 0
    sim = _csv(out / "sim.csv")
    assert len(sim) == 2 * M * n_starts["s_shape"]
    for r in sim:
        assert 0 < float(r["rms_expected_m"]) < 0.5 and float(r["rms_commanded_m"]) < 1e-3
    # the switch point is where the stored types along the line first change; the line runs
    # over the table's 2 seeds and the ones after them (sweep_seeds: line-only jobs), in seed order
    values = np.arange(0.5, 3.5 + 1e-9, 0.25)
    sweep = _csv(out / "sweep.csv")
    n = small_table.sweep_seeds
    assert n > len(small_table.seeds) and small_table.line_seeds == tuple(range(n))
    assert len(sweep) == n * M and sorted({int(r["seed"]) for r in sweep}) == list(range(n))
    assert all(t.shape == (n, len(values)) for t in res.sweep_types["v_shape"].values())
    assert {f["seed"] for f in res.fits} == {0, 1}  # the seeds past the table's report no fit
    for r in sweep:
        types = res.sweep_types["v_shape"][r["method"]][int(r["seed"])]
        change = np.flatnonzero(np.diff(types))
        assert int(r["n_changes"]) == change.size
        if change.size:
            assert float(r["switch_at"]) == pytest.approx((values[change[0]] + values[change[0] + 1]) / 2)
        else:
            assert r["switch_at"] == ""
    maps = _csv(out / "decision_maps.csv")
    assert len(maps) == 2 * M * 7 * 7  # v_shape and m_shape (2-D), 7 x 7 grid
    # the map's type at a start equals the type reproduced from that start, recomputed here
    from hmmr_bullet.core.metrics import types_followed
    from hmmr_bullet.experiments.reproduce import scenario_rollout

    sc = next(s for s in res.scenarios if s.name == "v_shape")
    cells = [r for r in maps if r["scenario"] == "v_shape" and r["method"] == "calinon"][::9]
    pts = np.array([[float(r["x"]), float(r["y"])] for r in cells])
    got = types_followed(scenario_rollout(sc, res.first["v_shape"].model, "calinon", pts).x, [t.dense() for t in sc.types])
    assert [sc.types[k].name for k in got] == [r["type"] for r in cells]


def test_decision_accuracy_is_the_counted_starts_that_give_their_side(small_run, small_table):
    from hmmr_bullet.experiments.decision import first_state_gap
    from hmmr_bullet.experiments.stats import wilson

    res, out = small_run
    sc = res.scenario("v_shape")
    values = res.switch_values("v_shape")
    low, high = (values >= 1.5) & (values <= 1.9), (values >= 2.1) & (values <= 2.5)  # 1.5, 1.75 | 2.25, 2.5
    assert low.sum() == 2 and high.sum() == 2
    rows = _csv(out / "decision.csv")
    assert len(rows) == small_table.sweep_seeds * len(small_table.methods)
    left, right = sc.type_index("left"), sc.type_index("right")
    for r in rows:
        types = res.sweep_types["v_shape"][r["method"]][int(r["seed"])]
        assert int(r["low_correct"]) == (types[low] == left).sum() and int(r["low_starts"]) == 2
        assert int(r["high_correct"]) == (types[high] == right).sum() and int(r["high_starts"]) == 2
        assert float(r["accuracy"]) == pytest.approx((int(r["low_correct"]) + int(r["high_correct"])) / 4)
        window = types[(values >= 1.5) & (values <= 2.5)]
        assert r["splits"] == ("true" if len(set(window)) > 1 else "false")
    model = res.first["v_shape"].model
    gaps = [float(r["gap_frames"]) for r in rows if r["seed"] == "0"]  # one fit: one gap for every method
    assert gaps == pytest.approx([first_state_gap(model, left, right)] * len(small_table.methods), rel=1e-5)
    for s in _csv(out / "decision_summary.csv"):
        mine = [r for r in rows if r["method"] == s["method"]]
        correct = sum(int(r["low_correct"]) + int(r["high_correct"]) for r in mine)
        n = small_table.sweep_seeds  # 4 counted starts per seed
        assert (int(s["n_seeds"]), int(s["correct"]), int(s["counted"])) == (n, correct, 4 * n)
        lo, hi = wilson(correct / (4 * n) * n, n)
        assert (float(s["ci_low"]), float(s["ci_high"])) == (pytest.approx(lo, rel=1e-5), pytest.approx(hi, rel=1e-5))
        assert s["never_split"].split() == [r["seed"] for r in mine if r["splits"] == "false"]
    # the report's section shows these numbers
    text = (out / "REPORT.md").read_text()
    section = text.split("#### Decision accuracy (v_shape)")[1].split("\n## ")[0]
    for s in _csv(out / "decision_summary.csv"):
        line = next(x for x in section.splitlines() if x.startswith(f"| `{s['method']}` |"))
        assert f"{float(s['accuracy']):.3f} [{float(s['ci_low']):.3f}–{float(s['ci_high']):.3f}]" in line


@pytest.mark.parametrize("argv, message", [
    (["table", "--seeds", "0"], "--seeds: expected an integer in [1, 10000], got '0'"),
    (["table", "--sweep-seeds", "0"], "--sweep-seeds: expected an integer in [1, 10000], got '0'"),
    (["table", "--scenario", "nope"], "nope: no such scenario"),
    (["table", "--sim", "gui"], "invalid choice: 'gui'"),
    (["table", "--sweep-step", "0"], "--sweep-step: expected a number in (0, 2e+06], got '0'"),
    (["table", "--sweep-step", "-0.1"], "--sweep-step: expected a number in (0, 2e+06], got '-0.1'"),
    (["table", "--sweep-step", "1e-9", "--scenario", "v_shape"], "at most 100,000"),
    (["table", "--grid", "1"], "argument --grid: expected 0 (no decision maps) or 2 to 1000 starts per axis, got 1"),
    (["table", "--seed", "-1"], "--seed: expected an integer in [0, 4294967295], got '-1'"),
    (["table", "--workers", "0"], "--workers: expected an integer in [1, 256], got '0'"),
])
def test_table_bad_arguments_give_one_line(capsys, argv, message):
    from hmmr_bullet.cli import main

    try:
        code = main(argv)
    except SystemExit as e:  # argparse errors exit from the parser
        code = e.code
    assert code == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_a_scenario_given_twice_is_refused(tmp_path, scenario_dir, small_table):
    from hmmr_bullet.errors import DataError

    copy = tmp_path / "v_again.toml"
    copy.write_text((scenario_dir / "v_shape.toml").read_text())
    with pytest.raises(DataError, match=rf"^scenarios: each scenario once, but v_shape is the \[scenario\] name of "
                                        rf".*v_shape\.toml, {copy}$"):
        run_table(replace(small_table, scenarios=("v_shape", str(copy))), progress=False)
    # one file by name and by path: it, once, not its path twice
    with pytest.raises(DataError, match=rf"^scenarios: {scenario_dir / 'v_shape.toml'} is given 2 times"):
        run_table(replace(small_table, scenarios=("v_shape", str(scenario_dir / "v_shape.toml"))), progress=False)


def test_a_failing_job_is_reported_as_one_line(tmp_path, monkeypatch, capsys):
    """A job that fails in a worker (here: seed 1's, patched before the workers fork) stops the
    table with one line, and nothing half-written is left behind."""
    import os

    from hmmr_bullet.cli import main
    from hmmr_bullet.errors import ModelError
    from hmmr_bullet.experiments import table

    parent, reproduce = os.getpid(), table.run_reproduce

    def failing(sc, methods, seed):
        if seed == 1:
            raise ModelError(f"seed {seed}: failed in {'a worker' if os.getpid() != parent else 'the parent'}")
        return reproduce(sc, methods, seed)

    monkeypatch.setattr(table, "run_reproduce", failing)
    out = tmp_path / "out"
    code = main(["table", "--scenario", "v_shape", "--seeds", "2", "--workers", "2", "--no-progress",
                 "--out", str(out), "--grid", "0", "--sim", "off"])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "seed 1: failed in a worker" in err, err
    assert not out.exists()


def test_an_over_parameterised_fit_is_one_note_from_any_number_of_workers(tmp_path, scenario_dir, capsys):
    """Every job of the table fits 17 states on 4 demonstrations of 30 samples (526 free
    parameters, 480 numbers): the table, its jobs in two worker processes, says so once on the
    terminal and once in REPORT.md, not once per job. The jobs warn nothing themselves (the
    suite makes a FitWarning an error)."""
    from hmmr_bullet.cli import main

    text = (scenario_dir / "v_shape.toml").read_text()
    for a, b in (("n_steps = 120", "n_steps = 30"), ("per_type = 4", "per_type = 2"), ("n_states = 10", "n_states = 17")):
        assert a in text
        text = text.replace(a, b)
    (tmp_path / "few.toml").write_text(text)
    code = main(["table", "--scenario", str(tmp_path / "few.toml"), "--seeds", "2", "--sweep-seeds", "3",
                 "--workers", "2", "--method", "hmmr", "--grid", "0", "--sim", "off",
                 "--out", str(tmp_path / "out")])
    out, err = capsys.readouterr()
    assert err == ""  # no progress bar in a pipe (it drew one there)
    note = ("note: v_shape: 17 states have 526 free parameters, more than the 480 numbers of the demonstrations "
            "(120 samples of 4)")
    assert code == 0 and out.count("free parameters") == 1 and note in out, out
    assert (tmp_path / "out" / "REPORT.md").read_text().count("17 states have 526 free parameters") == 1


@pytest.fixture(scope="module")
def table_process():
    """What one fresh interpreter saw as a table does its work: first the parent, loading what
    every job loads and forking two workers; then one table job of its own. Both facts come
    from a process that had imported nothing, so one process serves both tests below."""
    code = ("import dataclasses, json, sys\n"
            "from threadpoolctl import threadpool_info\n"
            "from hmmr_bullet.core import kernel\n"
            "from hmmr_bullet.experiments.table import load_job_libraries\n"
            "from hmmr_bullet.processes import Pool\n"
            "def pools(_):\n"
            "    return sorted({(p['internal_api'], p['num_threads']) for p in threadpool_info()})\n"
            "before = 'sklearn' in sys.modules\n"
            "load_job_libraries()\n"
            "b = kernel.build()\n"
            "loaded = [len(f.signatures) for f in (b.run_block, b.run_one)]\n"
            "with Pool(2, start='fork') as pool:\n"
            "    workers = pool.map(pools, range(2))\n"
            "from hmmr_bullet import Scenario\n"
            "from hmmr_bullet.experiments.table import TableConfig, run_job\n"
            "cfg = TableConfig(scenarios=('v_shape',), methods=('hmmr',), seeds=(0,), grid=3, sim='off')\n"
            "job = run_job(Scenario.load('v_shape'), 0, cfg)\n"
            "assert job.first is not None and job.map is not None and job.rows\n"
            "def walk(v):\n"
            "    if isinstance(v, (bytes, bytearray)): raise AssertionError('bytes in the result')\n"
            "    if isinstance(v, dict): [walk(x) for x in v.values()]\n"
            "    if isinstance(v, list): [walk(x) for x in v]\n"
            "for f in dataclasses.fields(job): walk(getattr(job, f.name))\n"
            "drew = ['matplotlib' in sys.modules, any(m.startswith('hmmr_bullet.output') for m in sys.modules)]\n"
            "print(json.dumps({'fork': [before, 'hmmlearn.hmm' in sys.modules, loaded, workers], 'job': drew}))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_a_job_returns_data_and_draws_nothing(table_process):
    """A table job (what a worker runs) returns numbers and runs, no figures: it loads no
    matplotlib, and its result holds no PNG bytes. The figures are output's, drawn from results."""
    assert table_process["job"] == [False, False]


def test_workers_are_forked_with_the_fit_libraries_and_the_loop_loaded_and_one_thread_per_pool(table_process):
    """The table loads what every job loads, then forks: this process has the fit's libraries
    and both builds of the compiled loop (so no worker imports or loads them again), and each
    worker runs with every thread pool at one thread."""
    before, fit_loaded, loaded, workers = table_process["fork"]
    assert not before and fit_loaded and all(n >= 1 for n in loaded)
    for pools in workers:
        assert {"openblas", "openmp"} <= {api for api, _ in pools} and all(n == 1 for _, n in pools), pools


def test_a_table_starts_no_more_workers_than_it_has_jobs(monkeypatch):
    from hmmr_bullet.experiments import table

    started = []

    def pool(workers, **options):
        started.append(workers)
        return real(workers, **options)

    real = table.Pool
    monkeypatch.setattr(table, "Pool", pool)
    cfg = table.TableConfig(scenarios=("s_shape",), methods=("gmm",), seeds=(0, 1), grid=0, sim="off")
    res = run_table(cfg, workers=5, progress=False)  # s_shape has no [sweep]: its 2 seeds are the jobs
    assert started == [2] and len(res.fits) == 2


@pytest.mark.parametrize("step", [0.0, -1.0, float("nan"), 3e6, 10**400, "0.5", True])
def test_a_bad_sweep_step_is_one_line_with_the_sweep_key_s_range(step):
    """The table's override of a [sweep] step has that key's range, from the Python API too
    (a string was a TypeError of numpy's)."""
    from hmmr_bullet.errors import DataError
    from hmmr_bullet.experiments.table import TableConfig, check_config

    with pytest.raises(DataError, match=r"^sweep step: expected a number in \(0, 2e\+06\], got ") as e:
        check_config(TableConfig(seeds=(0,), sweep_step=step))
    assert "\n" not in str(e.value)


def test_a_table_s_summaries_are_computed_once_by_experiments(small_run):
    """The set's writer and the report read the summaries from the result: each is made once,
    and is what experiments.stats and experiments.decision make of the rows."""
    from hmmr_bullet.experiments import stats
    from hmmr_bullet.experiments.decision import summarise_decision

    res, _ = small_run
    methods = res.config.methods
    assert res.comparison("v_shape") is res.comparison("v_shape")
    assert res.comparison("m_shape", 2) == stats.comparison(res.rows, "m_shape", methods, 2)
    assert res.comparison_rows() == [c for sc in res.scenarios for h in (1, 2)
                                     for c in stats.comparison(res.rows, sc.name, methods, h)]
    assert res.decision_summaries() == [r for sc in res.scenarios
                                        for r in summarise_decision(res.decision, res.sweep, sc.name, methods)]
    assert res.sweep_summary("v_shape") == stats.sweep_summary(res.sweep, "v_shape", methods)
    assert res.decision_summary("v_shape") and res.comparison_rows()
