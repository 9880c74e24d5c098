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
    (res1, one), (res2, two) = tables[1], tables[2]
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
    assert all(re.search(r"\*\*(agrees|differs|does not confirm)", v) for v in verdicts), verdicts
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
    for r in _csv(out / "sweep.csv"):
        assert r["switch_at"] == "" or 1.5 <= float(r["switch_at"]) <= 2.5
    maps = _csv(out / "decision_maps.csv")
    assert len(maps) == 2 * 5 * 7 * 7  # v_shape and m_shape (2-D), 7 x 7 grid
    assert {r["type"] for r in maps} <= {"left", "right"}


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


def test_two_hmms_are_paired_by_seed_and_start():
    rows = [_row(s, st, hmms=h, m1=1.0 + h * 0.1 + s * 0.01) for s in range(4) for st in ("a", "b") for h in (1, 2)]
    (r,) = two_hmm_comparison(rows, "sc", ["hmmr"])
    assert r["n_pairs"] == 8 and r["m1_diff_median"] == pytest.approx(0.1)
    assert r["p_wilcoxon"] < 0.05  # the same +0.1 in all 8 pairs


def test_verdicts_follow_the_numbers():
    agree = verdict_crossing([{"method": "gmm", "switch_rate": 0.9}, {"method": "hmmr", "switch_rate": 0.1}], "s")
    differ = verdict_crossing([{"method": "gmm", "switch_rate": 0.1}, {"method": "hmmr", "switch_rate": 0.2}], "s")
    assert "**agrees**" in agree and "**differs**" in differ
    sweep = [{"scenario": "v", "seed": s, "method": m, "switch_at": at, "n_changes": 1}
             for s, (h, c) in enumerate([(1.93, 1.60), (1.95, 1.63), (1.94, 1.62)])
             for m, at in (("hmmr", h), ("calinon", c))]
    text = verdict_switch(sweep_summary(sweep, "v", ["hmmr", "calinon"]))
    assert text.count("**agrees**") == 2 and "narrower than the paper's gap" in text


@pytest.mark.parametrize("argv, message", [
    (["table", "--seeds", "0"], "--seeds and --workers must be >= 1"),
    (["table", "--scenario", "nope"], "nope: no such scenario"),
    (["table", "--sim", "gui"], "invalid choice: 'gui'"),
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
