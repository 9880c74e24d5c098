"""The perturbation section of REPORT.md, its CSV and its two figures (output/perturbation.py,
output/figures.py), from the ``pushed_table`` fixture: v_shape, calinon and hmmr, seeds 0-1."""

from __future__ import annotations

import csv
import re

import pytest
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


def test_success_after_a_push_is_a_dot_per_method_size_and_loop_with_its_interval(pushed_table):
    """A row per method in each panel (a panel per push time): a marker per condition at the
    success rate over seeds, its shape the push's size, hollow for the open loop, with the
    Wilson interval as its bar, the conditions in the row top down (each size, its open loop
    after it); lines joining the methods' sizes piled up with eight methods."""
    from matplotlib.colors import to_hex

    from hmmr_bullet.output.figures import method_colour

    res, _, figs = pushed_table
    fig = figs["perturbation_success.png"]
    methods = list(res.config.methods)
    by_colour = {to_hex(method_colour(m)): m for m in methods}
    summary = pert.summarise(res.perturbation, "v_shape", methods)
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title().splitlines()[0] for ax in axes] == [f"v_shape, push {w} the decision"
                                                                 for w in pert.PUSH_TIMES]
    assert [ax.get_xlabel() for ax in axes] == ["", "success rate over seeds"]  # the bottom row's, shared
    assert [t.get_text() for t in axes[0].get_yticklabels()] == methods
    markers = set()  # (size, marker) pairs
    for ax, when in zip(axes, pert.PUSH_TIMES):
        order = [(s, loop) for s in pert.PUSH_SIZES for loop in ("closed", "open")
                 if loop == "closed" or (s, when) in pert.OPEN_LOOP]
        assert len(ax.containers) == len(methods) * len(order)  # one dot per method and condition
        for i, m in enumerate(methods):
            dots = sorted((c for c in ax.containers if by_colour[to_hex(c.lines[0].get_color())] == m),
                          key=lambda c: c.lines[0].get_ydata()[0])  # the row, top down
            assert len(dots) == len(order)
            for dot, (size, loop) in zip(dots, order):
                (x, y), = dot.lines[0].get_xydata()
                row = next(s for s in summary if (s["method"], s["time"], s["size"], s["loop"]) == (m, when, size, loop))
                assert round(y) == i and x == pytest.approx(row["success_rate"])
                lo, hi = dot.lines[2][0].get_segments()[0][:, 0]
                assert (lo, hi) == pytest.approx(row["success_ci"])  # the bar is its Wilson interval
                hollow = to_hex(dot.lines[0].get_markerfacecolor()) == "#ffffff"
                assert hollow == (loop == "open")
                markers.add((size, dot.lines[0].get_marker()))
    assert len(markers) == len({m for _, m in markers}) == len({s for s, _ in markers}) == len(pert.PUSH_SIZES)
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert [f"{s} push, closed loop" for s in pert.PUSH_SIZES] == labels[:3] and "95 % Wilson interval" in labels
    assert "medium push after the decision, open loop" in labels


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
