"""The perturbation section of REPORT.md, its CSV and its two figures (output/perturbation.py,
output/figures.py), from the ``pushed_table`` fixture: v_shape, calinon and hmmr, seeds 0-1."""

from __future__ import annotations

import csv
import re

from matplotlib.patches import FancyArrowPatch

from hmmr_bullet import Scenario
from hmmr_bullet.experiments import perturbation as pert
from hmmr_bullet.experiments.columns import PERTURBATION_COLUMNS
from hmmr_bullet.experiments.table import TableConfig


def test_the_csv_holds_every_pushed_run(pushed_table):
    res, out, _ = pushed_table
    with open(out / "perturbation.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == PERTURBATION_COLUMNS and len(rows) == len(res.perturbation) == 2 * 2 * 7
    assert {r["success"] for r in rows} <= {"true", "false"}


def test_the_report_states_the_pushes_in_newtons_and_millimetres_and_counts_successes(pushed_table):
    res, out, _ = pushed_table
    text = (out / "REPORT.md").read_text()
    section = text[text.index("## 8. Perturbation recovery"):text.index("## 9. Fits")]
    pushed = res.pushes["v_shape"]
    for size in pert.PUSH_SIZES:
        assert f"{pushed.forces[size]:.0f} ({1000 * pushed.displacement[size]:.0f})" in section
    for m in ("calinon", "hmmr"):
        rows = [r for r in res.perturbation if r["method"] == m and r["loop"] == "closed" and r["time"] == "after"]
        assert f"`{m}` {sum(r['success'] for r in rows)}/{len(rows)}" in section
    assert "open loop only medium after" in section and "figures/perturbation_success.png" in section
    assert "figures/v_shape_pushed_runs.png" in section
    assert "No pushes" not in text
    named = re.search(r"Every number below is in (.*) beside this file", text).group(1)
    assert "`perturbation.csv`" in named and "`sim.csv`" not in named  # no Table 1 on v_shape: no sim.csv
    assert sorted(re.findall(r"`([^`]+\.csv)`", named)) == sorted(p.name for p in out.glob("*.csv"))


def test_success_against_push_size_has_a_panel_per_time_and_bars_per_method(pushed_table):
    res, _, figs = pushed_table
    fig = figs["perturbation_success.png"]
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert len(axes) == len(pert.PUSH_TIMES)
    for ax in axes:
        assert ax.get_xlabel() == "push: free-arm displacement (mm)" and ax.get_ylabel() in ("success rate", "")
        assert len(ax.containers) >= 2  # an errorbar per method, closed loop (and open, after)
    after = next(ax for ax in axes if "after" in ax.get_title())
    assert len(after.containers) == 2 * 2  # calinon and hmmr, closed and open
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels[:2] == ["calinon", "hmmr"] and "open loop" in labels


def test_one_pushed_run_per_method_with_its_push_as_an_arrow(pushed_table):
    res, _, figs = pushed_table
    fig = figs["v_shape_pushed_runs.png"]
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title() for ax in axes] == ["calinon", "hmmr"]
    for ax in axes:
        arrows = [c for c in ax.get_children() if isinstance(getattr(c, "arrow_patch", None), FancyArrowPatch)]
        assert len(arrows) == 1
        assert ax.get_xlabel() in ("y (m)", "") and len(ax.lines) >= 2 + 3 * 2  # types, offline, 3 parts x 2 loops
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert {"arm, closed loop", "arm, open loop", "while pushed", "push (direction)"} <= set(labels)


def test_the_table_pushes_only_with_physics_and_when_asked(scenario_dir):
    v = Scenario.load(scenario_dir / "v_shape.toml")
    trident = Scenario.load(scenario_dir / "trident.toml")
    assert TableConfig().pushes(v) and not TableConfig().pushes(trident)
    assert not TableConfig(perturbation=False).pushes(v)
    assert not TableConfig(sim="kinematic").pushes(v) and not TableConfig(sim="off").pushes(v)
