"""`hmmr-bullet table`: a small version of the whole report, and its aggregation rules."""

import csv
import math
import re
from dataclasses import replace

import numpy as np
import pytest

from hmmr_bullet.report import TableConfig, comparison, run_table, sweep_summary, two_hmm_comparison, write_table
from hmmr_bullet.report_md import render_report, verdict_crossing, verdict_switch

SMALL = TableConfig(scenarios=("v_shape", "s_shape", "m_shape"), seeds=(0, 1), grid=7, sweep_step=0.25,
                    sim="kinematic")


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    """The small table with 1 worker (with figures) and with 2 worker processes (without)."""
    out = {}
    for workers in (1, 2):
        d = tmp_path_factory.mktemp(f"table{workers}")
        res = run_table(SMALL, workers=workers, progress=False)
        out[workers] = (res, write_table(res, d, figures=workers == 1).parent)
    return out


def _csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_results_do_not_depend_on_the_number_of_workers(tables):
    (res1, one), (_, two) = tables[1], tables[2]
    for name in ("runs.csv", "comparison.csv", "sweep.csv", "sim.csv", "decision_maps.csv"):
        assert (one / name).read_bytes() == (two / name).read_bytes(), name
    # the report's text too, once the figure links (made by one run only) are left out
    assert render_report(replace(res1, figures={}), one) == (two / "REPORT.md").read_text()


def test_report_has_every_section_and_its_figures(tables):
    res, out = tables[1]
    text = (out / "REPORT.md").read_text()
    for heading in ("## Where we agree with the paper", "## 1. Comparison per scenario", "### v_shape",
                    "### s_shape", "### m_shape", "## 2. Baxter end-effector RMS", "## 3. Switch point (v_shape)",
                    "## 4. Crossing failure", "## 5. Overcommitting", "## 6. m_shape with two HMMs", "## 7. Fits"):
        assert heading in text, heading
    # every verdict names its outcome
    verdicts = [line for line in text.splitlines() if line.startswith("- **")]
    assert len(verdicts) >= 5
    assert all(re.search(r"\*\*(agrees|differs|does not confirm|not testable)", v) for v in verdicts), verdicts
    images = re.findall(r"!\[[^]]*\]\(([^)]+)\)", text)
    assert {"figures/v_shape_switch_point.png", "figures/overcommit.png", "figures/v_shape_decision_map.png",
            "figures/m_shape_decision_map.png", "figures/s_shape_reproduce.png"} <= set(images)
    for img in images:
        assert (out / img).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", img
    assert "nan" not in text.lower() and "inf " not in text


def test_every_value_is_finite_and_in_range(tables):
    res, out = tables[1]
    runs = _csv(out / "runs.csv")
    # 3 scenarios x 2 seeds x 5 methods x their starts, plus m_shape again with two HMMs
    n_starts = {sc.name: len(sc.starts) for sc in res.scenarios}
    assert len(runs) == 2 * 5 * (sum(n_starts.values()) + n_starts["m_shape"])
    for r in runs:
        for k in ("m1", "m2", "m3", "completion", "overcommit"):
            assert math.isfinite(float(r[k])) and float(r[k]) >= 0, (k, r)
        assert r["success"] in ("true", "false") and r["switched"] in ("true", "false")
        assert r["decision_time"] == "" or 0 <= int(r["decision_time"]) < 100
    for r in _csv(out / "comparison.csv"):
        assert 0 <= float(r["success_rate"]) <= 1 and 0 <= float(r["switch_rate"]) <= 1
        assert float(r["m1_mean"]) >= 0 and float(r["m1_std"]) >= 0
    sim = _csv(out / "sim.csv")
    assert len(sim) == 2 * 5 * n_starts["s_shape"]
    for r in sim:
        assert 0 < float(r["rms_expected_m"]) < 0.5 and float(r["rms_commanded_m"]) < 1e-3
    # the switch point is where the stored types along the line first change
    values = np.arange(1.5, 2.5 + 1e-9, 0.25)
    sweep = _csv(out / "sweep.csv")
    assert len(sweep) == 2 * 5
    for r in sweep:
        types = res.sweep_types["v_shape"][r["method"]][int(r["seed"])]
        change = np.flatnonzero(np.diff(types))
        assert int(r["n_changes"]) == change.size
        if change.size:
            assert float(r["switch_at"]) == pytest.approx((values[change[0]] + values[change[0] + 1]) / 2)
        else:
            assert r["switch_at"] == ""
    maps = _csv(out / "decision_maps.csv")
    assert len(maps) == 2 * 5 * 7 * 7  # v_shape and m_shape (2-D), 7 x 7 grid
    # the map's type at a start equals the type reproduced from that start, recomputed here
    from hmmr_bullet.experiments import reproduce
    from hmmr_bullet.metrics import types_followed

    sc = next(s for s in res.scenarios if s.name == "v_shape")
    cells = [r for r in maps if r["scenario"] == "v_shape" and r["method"] == "calinon"][::9]
    pts = np.array([[float(r["x"]), float(r["y"])] for r in cells])
    got = types_followed(reproduce(sc, res.first["v_shape"].model, "calinon", pts).x, [t.dense() for t in sc.types])
    assert [sc.types[k].name for k in got] == [r["type"] for r in cells]


def _row(seed, start, method="hmmr", hmms=1, **kw):
    base = {"scenario": "sc", "seed": seed, "hmms": hmms, "start": start, "method": method, "success": True,
            "switched": False, "m1": 1.0, "m2": 1.0, "m3": 1.0, "decision_time": 3, "completion": 0.1,
            "overcommit": 0.2}
    return {**base, **kw}


def test_comparison_is_mean_and_std_over_seeds_of_the_mean_over_starts():
    rows = [_row(0, "a", m1=1.0), _row(0, "b", m1=3.0), _row(1, "a", m1=5.0, success=False),
            _row(1, "b", m1=7.0, decision_time=None, switched=True)]
    (c,) = comparison(rows, "sc", ["hmmr"])
    assert c["m1_mean"] == pytest.approx(4.0)  # per-seed means 2 and 6
    assert c["m1_std"] == pytest.approx(np.std([2.0, 6.0], ddof=1))
    assert c["success_rate"] == pytest.approx(0.75) and c["switch_rate"] == pytest.approx(0.25)
    assert c["decision_time_mean"] == pytest.approx(3.0)  # the run that never decided is left out
    assert comparison(rows, "sc", ["calinon"]) == []


def test_two_hmms_are_paired_by_seed():
    # seeds differ a lot (0.5 per seed), the second HMM lowers M1 by 0.1 + 0.01 * seed on every
    # seed; pairing by seed sees it, pairing in row order (shuffled) would not
    rows = [_row(s, st, hmms=h, m1=1.0 + 0.5 * s + (st == "b") - (h == 2) * (0.1 + 0.01 * s))
            for s in range(8) for st in ("a", "b") for h in (1, 2)]
    np.random.default_rng(0).shuffle(rows)
    (r,) = two_hmm_comparison(rows, "sc", ["hmmr"])
    assert r["n_seeds"] == 8 and r["m1_diff_median"] == pytest.approx(-0.135)
    assert r["p_wilcoxon"] < 0.01 and r["p_holm"] == r["p_wilcoxon"]  # one method: Holm changes nothing
    assert r["success_1"] == r["success_2"] == 1.0


def test_holm_adjusts_and_keeps_order():
    from hmmr_bullet.report import holm

    assert holm([0.01, 0.04, None, 0.03]) == pytest.approx([0.03, 0.06, None, 0.06], abs=1e-12)


def _crossing(gmm_switches, hmmr_switches):
    """8 seeds x 3 starts; ``*_switches(seed, start)`` says whether that run switched."""
    rows = [_row(s, st, method=m, switched=f(s, st))
            for s in range(8) for st in range(3) for m, f in (("gmm", gmm_switches), ("hmmr", hmmr_switches))]
    return verdict_crossing(rows, comparison(rows, "sc", ["gmm", "hmmr"]), "sc")


def test_verdicts_follow_the_numbers():
    assert "**agrees**" in _crossing(lambda s, st: st > 0, lambda s, st: s == 0 and st == 0)
    assert "**does not confirm**" in _crossing(lambda s, st: st == 0, lambda s, st: st == 0)
    assert "failure is not reproduced: **differs**" in _crossing(lambda s, st: False, lambda s, st: st == 1)
    sweep = [{"scenario": "v", "seed": s, "method": m, "switch_at": at, "n_changes": 1}
             for s, (h, c) in enumerate([(1.93, 1.60), (1.95, 1.63), (1.94, 1.62)])
             for m, at in (("hmmr", h), ("calinon", c))]
    text = verdict_switch(sweep_summary(sweep, "v", ["hmmr", "calinon"]))
    assert text.count("**agrees**") == 2 and "the paper's order, on 3 of 3." in text
    flipped = [dict(r, switch_at=r["switch_at"] + (0.5 if r["seed"] == 0 and r["method"] == "calinon" else 0.0))
               for r in sweep]
    text = verdict_switch(sweep_summary(flipped, "v", ["hmmr", "calinon"]))
    assert "on 2 of 3: a single run per method, as in the paper, can give either order" in text
    few = [r for r in sweep if r["seed"] < 2]
    assert verdict_switch(sweep_summary(few, "v", ["hmmr", "calinon"])).count("**not testable**") == 2


@pytest.mark.parametrize("argv, message", [
    (["table", "--seeds", "0"], "--seeds: expected at least 1, got 0"),
    (["table", "--scenario", "nope"], "nope: no such scenario"),
    (["table", "--sim", "gui"], "invalid choice: 'gui'"),
    (["table", "--sweep-step", "0"], "sweep step: expected a number > 0, got 0.0"),
    (["table", "--sweep-step", "-0.1"], "sweep step: expected a number > 0"),
    (["table", "--sweep-step", "1e-9", "--scenario", "v_shape"], "at most 100,000"),
    (["table", "--grid", "1"], "grid: expected 0 (no decision maps) or at least 2"),
    (["table", "--seed", "-1"], "--seed: expected an integer >= 0, got -1"),
    (["table", "--workers", "0"], "--workers: expected at least 1"),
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


def test_a_scenario_given_twice_is_refused(tmp_path, scenario_dir):
    from hmmr_bullet.errors import DataError

    copy = tmp_path / "v_again.toml"
    copy.write_text((scenario_dir / "v_shape.toml").read_text())
    with pytest.raises(DataError, match="v_shape is given more than once"):
        run_table(replace(SMALL, scenarios=("v_shape", str(copy))), progress=False)


def test_a_failing_job_is_reported_as_one_line(tmp_path, scenario_dir, capsys):
    """A job that fails in a worker (here: an unstable gain, known only at rollout) stops the
    table with one line, and nothing half-written is left behind."""
    from hmmr_bullet.cli import main

    bad = tmp_path / "unstable.toml"
    bad.write_text((scenario_dir / "v_shape.toml").read_text().replace("kp_max = 200.0", "kp_max = 30000.0"))
    out = tmp_path / "out"
    code = main(["table", "--scenario", str(bad), "--seeds", "2", "--workers", "2", "--no-progress",
                 "--out", str(out), "--grid", "0"])
    err = capsys.readouterr().err
    assert code == 2 and "unstable gains" in err and err.count("\n") == 1
    assert not out.exists()
