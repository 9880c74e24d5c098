"""Every command's figure, read from the drawn matplotlib axes: one panel per method (or
start) where curves would pile up, titles and axis labels with units, a legend entry for
every kind of line drawn, and the data the command wrote beside it; progress bars show on
a terminal and not in a pipe."""

from __future__ import annotations

import csv
import fcntl
import os
import pty
import re
import select
import struct
import subprocess
import sys
import termios

import numpy as np
import pytest
from matplotlib.colors import to_hex, to_rgb
from matplotlib.image import AxesImage
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle

from hmmr_bullet import Scenario
from hmmr_bullet.cli import main
from hmmr_bullet.output.figure_style import TYPE_COLOURS
from hmmr_bullet.output.figures import method_colour

METHODS = ["gmm", "hmmr"]
TWO = ["--method", "gmm", "--method", "hmmr"]
PNG = b"\x89PNG\r\n\x1a\n"


def panels(fig) -> dict[tuple[int, int], object]:
    """The figure's panels with data, by (row, column) of its grid."""
    out = {}
    for ax in fig.axes:
        if ax.get_visible() and ax.has_data():
            spec = ax.get_subplotspec()
            out[spec.rowspan.start, spec.colspan.start] = ax
    return out


def legend_entries(fig) -> dict[str, object]:
    """Label -> handle of every legend entry, the figure's own legends and the panels'."""
    legends = [*fig.legends, *(ax.get_legend() for ax in fig.axes if ax.get_legend() is not None)]
    return {t.get_text(): h for leg in legends for t, h in zip(leg.get_texts(), leg.legend_handles)}


def style(line) -> tuple[str, str, str]:
    return to_hex(line.get_color()), line.get_linestyle(), str(line.get_marker())


def unnamed_lines(fig, ax, own: str) -> list:
    """Lines of ``ax`` that no legend entry describes: neither an entry's colour, line style
    and marker, nor a start's line style in ``own``, the colour of the panel's method."""
    entries = legend_entries(fig)
    styles = {style(h) for h in entries.values() if isinstance(h, Line2D)}
    start_styles = {h.get_linestyle() for label, h in entries.items() if label.startswith("start")}
    return [ln for ln in ax.get_lines()
            if style(ln) not in styles and not (to_hex(ln.get_color()) == own and ln.get_linestyle() in start_styles)]


def own_lines(ax, method: str) -> list:
    return [ln for ln in ax.get_lines() if to_hex(ln.get_color()) == to_hex(method_colour(method))]


def check_written(path, fig) -> None:
    """The file is a PNG of this figure: its shape, at one resolution (>= 100 dpi) both ways."""
    data = path.read_bytes()
    assert data[:8] == PNG
    pixels = np.array(struct.unpack(">II", data[16:24]), float)  # the IHDR chunk: width, height
    dpi = pixels / fig.get_size_inches()
    assert abs(dpi[0] - dpi[1]) < 1.0 and dpi.min() >= 100, dpi
    assert clipped_text(fig) == []


def clipped_text(fig) -> list[str]:
    """What reaches past the figure's edges, where the PNG cuts it off: each panel (named by
    its title or labels) whose drawn extent (ticks, labels, title) does, the figure's legends
    and its title."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)  # a closed figure has lost its own canvas
    canvas.draw()  # the layout, as savefig made it
    renderer = canvas.get_renderer()
    box = fig.bbox
    parts = [(ax.get_title() or ax.get_ylabel() or ax.get_xlabel() or "a panel", ax)
             for ax in fig.axes if ax.get_visible()]
    parts += [("the legend", leg) for leg in fig.legends]
    if fig._suptitle is not None:
        parts.append(("the title", fig._suptitle))
    out = []
    for name, artist in parts:
        e = artist.get_tightbbox(renderer) if hasattr(artist, "get_tightbbox") else artist.get_window_extent(renderer)
        if e is not None and (e.x0 < box.x0 - 1 or e.y0 < box.y0 - 1 or e.x1 > box.x1 + 1 or e.y1 > box.y1 + 1):
            out.append(name)
    return out


def check_method_columns(fig, methods, sc, starts: list[np.ndarray], axes=(0, 1)) -> None:
    """The figures of ``reproduce`` on a scenario: paths above and speeds below, one column
    per method, and every drawn line named by the legend."""
    p = panels(fig)
    assert sorted(p) == [(r, c) for r in (0, 1) for c in range(len(methods))]
    a, b = axes
    assert p[0, 0].get_ylabel() == f"{'xyz'[b]} ({sc.units})" and p[1, 0].get_ylabel() == f"speed ({sc.units}/s)"
    for c, m in enumerate(methods):
        top, bottom = p[0, c], p[1, c]
        assert top.get_title() == m
        assert top.get_xlabel() == f"{'xyz'[a]} ({sc.units})" and bottom.get_xlabel() == "t (s)"
        assert unnamed_lines(fig, top, to_hex(method_colour(m))) == [], m
        paths = own_lines(top, m)
        assert len(paths) == len(starts), m
        np.testing.assert_allclose([ln.get_xydata()[0] for ln in paths], np.array(starts)[:, [a, b]], atol=1e-12)
        speeds = own_lines(bottom, m)
        assert len(speeds) == len(starts)
        for ln, path in zip(speeds, paths):
            t, speed = ln.get_xydata().T
            np.testing.assert_allclose(t, np.arange(len(t)) * sc.tau, atol=1e-12)  # seconds
            assert speed[0] == 0.0 and np.all(speed >= 0)  # from rest
            # the speed drawn below is the path's above: |x_{t+1} - x_t| / tau is the speed at t + 1
            step = np.linalg.norm(np.diff(path.get_xydata(), axis=0), axis=1) / sc.tau
            if len(starts[0]) == 2:
                np.testing.assert_allclose(speed[1:], step, rtol=1e-9, atol=1e-9)


def test_reproduce_figure(tmp_path, drawn_figures):
    assert main(["reproduce", "v_shape", *TWO, "--out", str(tmp_path)]) == 0
    fig = drawn_figures["reproduce.png"]
    check_written(tmp_path / "reproduce.png", fig)
    sc = Scenario.load("v_shape")
    check_method_columns(fig, METHODS, sc, [s.point for s in sc.starts])
    assert set(legend_entries(fig)) == {*(f"demonstrations: {t}" for t in sc.type_names), "expected (noise-free)",
                                        "HMM states (1, 2 sigma)", *(f"start {s.name}" for s in sc.starts)}


def test_eight_methods_go_in_two_bands_of_four(tmp_path, drawn_figures):
    """Eight columns made the figure 22 in wide: its ticks shrank below reading size at a
    page's width. Methods 5-8 go in a second band of rows, their y axes labelled again."""
    from hmmr_bullet.core.activation import METHODS

    assert main(["reproduce", "v_shape", "--out", str(tmp_path)]) == 0
    fig = drawn_figures["reproduce.png"]
    check_written(tmp_path / "reproduce.png", fig)
    assert len(METHODS) == 8 and fig.get_size_inches()[0] <= 12.0
    p = panels(fig)
    assert sorted(p) == [(r, c) for r in range(4) for c in range(4)]
    for k, m in enumerate(METHODS):
        band, c = divmod(k, 4)
        top, bottom = p[2 * band, c], p[2 * band + 1, c]
        assert top.get_title() == m and own_lines(top, m) and own_lines(bottom, m)
        labelled = ("y (units)", "speed (units/s)") if c == 0 else ("", "")
        assert (top.get_ylabel(), bottom.get_ylabel()) == labelled


@pytest.mark.parametrize("n_methods", [1, 2, 5])
def test_a_decision_map_of_any_number_of_methods_holds_its_legend_and_title(tmp_path, drawn_figures, n_methods):
    """Its legend, a row of every type, the demonstrations and the starts, ran past the edges of
    a figure of one or two methods (and three types); five methods take a second band."""
    from hmmr_bullet.output.figures import decision_map_figure

    sc = Scenario.load("trident")  # three types
    demos = sc.demonstrations(0)
    xs, ys = np.linspace(-3.0, 3.0, 6), np.linspace(0.0, 5.0, 5)
    rng = np.random.default_rng(0)
    types = {f"method{k}": rng.integers(0, len(sc.types), (len(ys), len(xs))) for k in range(n_methods)}
    decision_map_figure(sc, demos, xs, ys, types, tmp_path / "map.png")
    fig = drawn_figures["map.png"]
    check_written(tmp_path / "map.png", fig)  # nothing past the edges
    p = panels(fig)
    assert sorted(p) == [divmod(k, 4) for k in range(n_methods)]
    for k, m in enumerate(types):
        assert p[divmod(k, 4)].get_title() == m
        assert p[divmod(k, 4)].get_ylabel() == (f"start y ({sc.units})" if k % 4 == 0 else "")
    assert set(legend_entries(fig)) == {*(f"type produced: {t.name}" for t in sc.types), "demonstrations",
                                        "the scenario's start points"}


@pytest.mark.parametrize("dim", [1, 2])
def test_a_saved_model_s_figure_of_eight_methods_goes_in_two_bands(tmp_path, drawn_figures, dim):
    from hmmr_bullet import TrajectoryModel
    from hmmr_bullet.core.activation import METHODS

    t = np.arange(60) * 0.02
    arc = np.column_stack([t, np.sin(np.pi * t / 2.4)])[:, :dim]
    demos = [sign * arc for sign in (1.0, 1.0, -1.0, -1.0)]
    model = TrajectoryModel(6, random_state=0).fit(demos, dt=0.02, labels=[0, 0, 1, 1]).save(tmp_path / "m.npz")
    assert main(["reproduce", "--model", str(model), "--start", *["0.1"] * dim, "--out", str(tmp_path / "o")]) == 0
    fig = drawn_figures["trajectory.png"]
    check_written(tmp_path / "o" / "trajectory.png", fig)  # nothing past the edges
    p = panels(fig)
    assert sorted(p) == [(r, c) for r in range(4) for c in range(4)]
    path_label = "x (units)" if dim == 1 else "y (units)"
    for k, m in enumerate(METHODS):
        band, c = divmod(k, 4)
        top, bottom = p[2 * band, c], p[2 * band + 1, c]
        assert top.get_title() == m and own_lines(top, m) and own_lines(bottom, m)
        labelled = (path_label, "speed (units/s)") if c == 0 else ("", "")
        assert (top.get_ylabel(), bottom.get_ylabel()) == labelled


def test_model_figure(tmp_path, drawn_figures):
    from hmmr_bullet import TrajectoryModel

    d = Scenario.load("v_shape").demonstrations(0)
    model = TrajectoryModel(8, random_state=0).fit(d.positions, dt=d.dt, labels=d.labels).save(tmp_path / "m.npz")
    assert main(["reproduce", "--model", str(model), "--start", "2", "1", *TWO, "--out", str(tmp_path / "o")]) == 0
    fig = drawn_figures["trajectory.png"]
    check_written(tmp_path / "o" / "trajectory.png", fig)
    p = panels(fig)
    assert sorted(p) == [(0, 0), (0, 1), (1, 0), (1, 1)]
    assert set(legend_entries(fig)) == {"HMM states (1, 2 sigma)", "start"}
    assert p[0, 0].get_ylabel() == "y (units)" and p[1, 0].get_ylabel() == "speed (units/s)"
    for c, m in enumerate(METHODS):
        assert p[0, c].get_title() == m and p[0, c].get_xlabel() == "x (units)" and p[1, c].get_xlabel() == "t (s)"
        assert unnamed_lines(fig, p[0, c], "") == own_lines(p[0, c], m)  # the method's line: its title names it
        (path,) = own_lines(p[0, c], m)
        np.testing.assert_array_equal(path.get_xydata()[0], [2.0, 1.0])
        (speed,) = own_lines(p[1, c], m)
        assert speed.get_xydata()[0, 1] == 0.0


def test_one_method_s_sim_figure_holds_its_title_and_legend_and_shows_micrometres(tmp_path, drawn_figures):
    """One column is narrower than its title and legend: the figure keeps a width that holds
    them. A model run is off its commanded path by micrometres, which the error axis says in
    um (mm ticks would read 0.000x)."""
    from hmmr_bullet import TrajectoryModel

    d = Scenario.load("v_shape").demonstrations(0)
    model = TrajectoryModel(8, random_state=0).fit(d.positions, dt=d.dt, velocities=d.velocities,
                                                   labels=d.labels).save(tmp_path / "m.npz")
    assert main(["sim", "--model", str(model), "--start", "1.5", "1", "--start", "2.5", "1", "--method", "hmmr",
                 "--kinematic", "--workers", "1", "--no-progress", "--out", str(tmp_path / "o")]) == 0
    fig = drawn_figures["sim.png"]
    check_written(tmp_path / "o" / "sim.png", fig)  # nothing past the edges
    p = panels(fig)
    assert sorted(p) == [(0, 0), (1, 0)] and p[0, 0].get_title() == "hmmr"
    assert p[1, 0].get_ylabel() == "distance to commanded\nat the same t (µm)"
    errors = own_lines(p[1, 0], "hmmr")
    assert len(errors) == 2 and 0 < max(e.get_ydata().max() for e in errors) < 100.0
    assert set(legend_entries(fig)) == {"achieved (the column's method)", "commanded", "start start0", "start start1"}


def test_a_1d_model_s_figure_draws_its_path_over_time(tmp_path, drawn_figures):
    """One coordinate: no plane to draw ellipses in; the path over time, the states as bands."""
    from hmmr_bullet import TrajectoryModel

    t = np.arange(60) * 0.02
    demos = [sign * np.sin(np.pi * t / 2.4)[:, None] for sign in (1.0, 1.0, -1.0, -1.0)]
    fitted = TrajectoryModel(6, random_state=0).fit(demos, dt=0.02, labels=[0, 0, 1, 1])
    model = fitted.save(tmp_path / "m.npz")
    assert main(["reproduce", "--model", str(model), "--start", "0.5", *TWO, "--out", str(tmp_path / "o")]) == 0
    fig = drawn_figures["trajectory.png"]
    check_written(tmp_path / "o" / "trajectory.png", fig)
    p = panels(fig)
    assert sorted(p) == [(0, 0), (0, 1), (1, 0), (1, 1)]
    assert set(legend_entries(fig)) == {"HMM states (mean; 1, 2 sigma bands)", "start"}
    assert p[0, 0].get_ylabel() == "x (units)"
    for c, m in enumerate(METHODS):
        assert p[0, c].get_xlabel() == "t (s)" and p[1, c].get_xlabel() == "t (s)"
        assert unnamed_lines(fig, p[0, c], "") == own_lines(p[0, c], m)
        (path,) = own_lines(p[0, c], m)
        np.testing.assert_array_equal(path.get_xydata()[0], [0.0, 0.5])
        assert len(p[0, c].patches) == 2 * fitted.n_states_  # a 1- and a 2-sigma band per state


def test_compare_figure_shows_the_summary_it_wrote(tmp_path, drawn_figures):
    assert main(["compare", "v_shape", *TWO, "--seeds", "2", "--no-progress", "--out", str(tmp_path)]) == 0
    fig = drawn_figures["compare.png"]
    check_written(tmp_path / "compare.png", fig)
    sc = Scenario.load("v_shape")
    summary = {(r["start"], r["method"]): r for r in csv.DictReader((tmp_path / "compare_summary.csv").open())}
    p = panels(fig)
    assert sorted(p) == [(0, c) for c in range(len(sc.starts))]  # one panel per start
    assert p[0, 0].get_ylabel() == "share of 2 seeds"
    assert set(legend_entries(fig)) == {"success (95 % Wilson interval)", "switched type (where any did)"}
    for c, s in enumerate(sc.starts):
        ax = p[0, c]
        assert ax.get_title() == f"{s.name} ({s.expect or 'any'})"
        assert [t.get_text() for t in ax.get_xticklabels()] == METHODS
        bars = [r for r in ax.patches if isinstance(r, Rectangle)]
        assert [to_hex(r.get_facecolor()) for r in bars] == [to_hex(method_colour(m)) for m in METHODS]
        heights = [r.get_height() for r in bars]
        np.testing.assert_allclose(heights, [float(summary[s.name, m]["success_rate"]) for m in METHODS])
        # a cross per method whose runs switched (a cross at 0 would read as a tick mark)
        switched = [ln.get_xydata() for ln in ax.get_lines() if ln.get_marker() == "x"]
        expected = [[i, float(summary[s.name, m]["switch_rate"])] for i, m in enumerate(METHODS)
                    if float(summary[s.name, m]["switch_rate"]) > 0]
        np.testing.assert_allclose(np.vstack(switched) if switched else np.empty((0, 2)),
                                   np.array(expected).reshape(-1, 2))


@pytest.mark.parametrize("methods", [METHODS, METHODS[::-1]])  # the paper line on a later panel, on the first
def test_sweep_figure_shows_the_switch_points_it_wrote(tmp_path, drawn_figures, methods):
    from hmmr_bullet.experiments.paper import SWITCH_AT

    argv = [a for m in methods for a in ("--method", m)]
    assert main(["sweep", "v_shape", *argv, "--seeds", "2", "--no-progress", "--out", str(tmp_path)]) == 0
    fig = drawn_figures["sweep.png"]
    check_written(tmp_path / "sweep.png", fig)
    sc = Scenario.load("v_shape")
    rows = {(int(r["seed"]), r["method"]): r for r in csv.DictReader((tmp_path / "sweep.csv").open())}
    p = panels(fig)
    assert sorted(p) == [(r, 0) for r in range(len(methods))]  # one panel per method
    assert p[1, 0].get_xlabel() == "start x (units; the other coordinates those of 'unbiased')"
    entries = legend_entries(fig)
    assert set(sc.type_names) <= set(entries)
    for r, m in enumerate(methods):
        ax = p[r, 0]
        assert ax.get_ylabel() == f"{m}\nseed"
        (img,) = [im for im in ax.get_children() if isinstance(im, AxesImage)]
        types = np.asarray(img.get_array())
        assert types.shape[0] == 2  # a row per seed
        left, right = img.get_extent()[:2]
        width = (right - left) / types.shape[1]
        values = left + width * (np.arange(types.shape[1]) + 0.5)  # the start coordinate of each column
        np.testing.assert_allclose(values[[0, -1]], [sc.sweep.first, sc.sweep.last], atol=1e-9)
        for seed in (0, 1):
            row, written = types[seed], rows[seed, m]
            assert sc.type_names[row[0]] == written["low_type"] and sc.type_names[row[-1]] == written["high_type"]
            change = np.flatnonzero(np.diff(row))
            assert len(change) == int(written["n_changes"])
            if len(change):
                at = (values[change[0]] + values[change[0] + 1]) / 2
                assert at == pytest.approx(float(written["switch_at"]), abs=1e-9)
        paper = [ln for ln in ax.get_lines() if ln.get_label().startswith("paper")]
        if m in SWITCH_AT:
            (line,) = paper
            assert line.get_label() == f"paper: {SWITCH_AT[m]}" and line.get_label() in entries
            assert line.get_xdata()[0] == SWITCH_AT[m]
        else:
            assert paper == []


def test_sim_figure_draws_the_error_it_shows_in_mm(tmp_path, drawn_figures):
    # one worker: the figures are drawn in this process, where drawn_figures sees them
    assert main(["sim", "v_shape", *TWO, "--kinematic", "--workers", "1", "--no-progress",
                 "--out", str(tmp_path)]) == 0
    fig = drawn_figures["sim.png"]
    check_written(tmp_path / "sim.png", fig)
    sc = Scenario.load("v_shape")
    assert fig._suptitle.get_text().startswith(f"v_shape, seed {sc.seed}: end effector on Baxter")
    p = panels(fig)
    assert sorted(p) == [(0, 0), (0, 1), (1, 0), (1, 1)]
    # v_shape is drawn on the box's y-z plane: the two axes with the widest spread
    assert p[0, 0].get_ylabel() == "z (m)" and p[1, 0].get_ylabel() == "distance to expected\nat the same t (mm)"
    entries = legend_entries(fig)
    assert set(entries) == {"achieved (the column's method)", "expected", *(f"start {s.name}" for s in sc.starts)}
    # read row by row, the legend gives the starts in the order of the panels' RMS titles
    (legend,) = fig.legends
    texts = list(legend.get_texts())
    shown = sorted(texts, key=lambda t: (-round(t.get_window_extent().y0), t.get_window_extent().x0))
    assert [t.get_text() for t in shown if t.get_text().startswith("start ")] == [f"start {s.name}" for s in sc.starts]
    with open(tmp_path / "sim.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    # the achieved paths' entry shows every column's colour, side by side (its first artist is the first's)
    assert to_hex(entries["achieved (the column's method)"].get_color()) == to_hex(method_colour(METHODS[0]))
    for c, m in enumerate(METHODS):
        top, bottom = p[0, c], p[1, c]
        assert top.get_title() == m and top.get_xlabel() == "y (m)" and bottom.get_xlabel() == "t (s)"
        assert unnamed_lines(fig, top, to_hex(method_colour(m))) == []
        expected = [ln for ln in top.get_lines() if style(ln)[:2] == ("#000000", "--")]
        achieved, errors = own_lines(top, m), own_lines(bottom, m)
        assert len(expected) == len(achieved) == len(errors) == len(sc.starts)
        for ref, got, err in zip(expected, achieved, errors):
            # the path's third coordinate stays on the plane to the IK tolerance (1e-5 m)
            gap = np.linalg.norm(got.get_xydata() - ref.get_xydata(), axis=1) * 1000.0
            np.testing.assert_allclose(err.get_ydata(), gap, rtol=0, atol=0.05)
        assert max(err.get_ydata().max() for err in errors) > 1.0  # errors of metres would be drawn 1000x
        # the panel's title: the paper's measure of each start, as sim.csv holds it (in mm)
        rms = [float(r["rms_expected_coord_m"]) * 1000.0 for s in sc.starts for r in rows
               if r["method"] == m and r["start"] == s.name]
        assert bottom.get_title() == "RMS per coordinate (mm)\n" + " / ".join(f"{v:.3g}" for v in rms)


def _one_row_table_figure(small_run, table_figures, name: str):
    """The 1-worker table, its methods, its figure ``name`` (checked against the file written)
    and the figure's panels, which must be one row of one panel per method."""
    res, out = small_run
    methods = list(res.config.methods)
    fig = table_figures[name]
    check_written(out / "figures" / name, fig)
    p = panels(fig)
    assert sorted(p) == [(0, c) for c in range(len(methods))]
    return res, out, methods, fig, p


@pytest.mark.slow
def test_table_figures_show_the_table(small_run, table_figures):
    res, out, methods, fig, p = _one_row_table_figure(small_run, table_figures, "v_shape_decision_map.png")
    v = res.scenario("v_shape")
    assert p[0, 0].get_ylabel() == f"start y ({v.units})"
    entries = legend_entries(fig)  # everything drawn: the types' fills, the demonstrations, the starts
    assert set(entries) == {*(f"type produced: {t.name}" for t in v.types), "demonstrations",
                            "the scenario's start points"}
    starts = entries["the scenario's start points"]
    mp = res.maps["v_shape"]
    for c, m in enumerate(methods):
        ax = p[0, c]
        assert ax.get_title() == m and ax.get_xlabel() == f"start x ({v.units})"
        (img,) = [im for im in ax.get_children() if isinstance(im, AxesImage)]
        np.testing.assert_array_equal(img.get_array(), mp.types[m])  # the map drawn is the map computed
        (drawn,) = [ln for ln in ax.get_lines() if style(ln) == style(starts)]
        np.testing.assert_array_equal(drawn.get_xydata(), [s.point for s in v.starts])

    fig = table_figures["v_shape_switch_point.png"]
    p = panels(fig)
    assert sorted(p) == [(r, 0) for r in range(len(methods))]
    for r, m in enumerate(methods):
        (img,) = [im for im in p[r, 0].get_children() if isinstance(im, AxesImage)]
        np.testing.assert_array_equal(img.get_array(), res.sweep_types["v_shape"][m])
        assert p[r, 0].get_ylabel() == f"{m}\nseed"

    s = res.scenario("s_shape")
    fig = table_figures["s_shape_reproduce.png"]
    check_written(out / "figures" / "s_shape_reproduce.png", fig)
    check_method_columns(fig, methods, s, [st.point for st in s.starts], axes=(1, 2))  # 3-D: drawn on y-z

    fig = table_figures["crossing_failure.png"]  # 3-D: every axis labelled in the scenario's units
    path_ax, dist_ax = fig.axes
    assert [path_ax.get_xlabel(), path_ax.get_ylabel(), path_ax.get_zlabel()] == [f"{a} ({s.units})" for a in "xyz"]
    assert dist_ax.get_ylabel() == f"nearest distance ({s.units})" and dist_ax.get_xlabel() == "t (s)"
    drawn = {ln.get_label() for ln in path_ax.get_lines()}
    assert drawn == {t.get_text() for t in path_ax.get_legend().get_texts()} and "its start" in drawn


@pytest.mark.slow
def test_the_overcommit_figure_gives_each_method_its_velocity_and_jumps(small_run, table_figures):
    """A column per method (eight piled up in one panel): the velocity per axis above, the jump
    per step below on one scale, the jumps of at least JUMP_MARK marked after the first steps
    from rest (shaded: the overcommit measure skips them), and each method's overcommit in its
    title, the number runs.csv holds for that run."""
    from hmmr_bullet.core.metrics import OVERCOMMIT_SKIP as skip
    from hmmr_bullet.output.figures import JUMP_MARK

    res, _ = small_run
    methods = list(res.config.methods)
    fig = table_figures["overcommit.png"]
    s = res.scenario("s_shape")
    p = panels(fig)
    assert sorted(p) == [(r, c) for r in (0, 1) for c in range(len(methods))]
    assert p[0, 0].get_ylabel() == f"velocity ({s.units}/s)" and p[1, 0].get_ylabel() == "jump / mean demo speed (1)"
    start = fig._suptitle.get_text().split("'")[1]
    for c, m in enumerate(methods):
        top, bottom = p[0, c], p[1, c]
        assert top.get_title() == m and top.get_xlabel() == bottom.get_xlabel() == "t (s)"
        velocity = own_lines(top, m)
        assert [ln.get_linestyle() for ln in velocity] == ["-", "--", ":"]  # x, y, z
        v = np.column_stack([ln.get_ydata() for ln in velocity])
        (jumps,) = [ln for ln in own_lines(bottom, m) if ln.get_marker() in ("None", "", None)]
        t, j = jumps.get_xydata().T
        # the jump drawn is the velocity drawn above, differenced, over the demonstrations' mean speed
        np.testing.assert_allclose(j, np.linalg.norm(np.diff(v, axis=0), axis=1) / s.mean_speed, rtol=1e-12)
        (marks,) = [ln for ln in bottom.get_lines() if ln.get_marker() == "v"]
        marked = np.flatnonzero(j[skip:] >= JUMP_MARK) + skip
        np.testing.assert_allclose(marks.get_xydata().reshape(-1, 2), np.column_stack([t[marked], j[marked]]))
        (row,) = [r for r in res.rows if (r["scenario"], r["seed"], r["hmms"], r["start"], r["method"])
                  == ("s_shape", res.config.seeds[0], 1, start, m)]
        assert bottom.get_title() == f"overcommit {row['overcommit']:.2f}"
        for ax in (top, bottom):  # steps 0..skip shaded: the jumps into steps 1..skip
            (span,) = ax.patches
            assert (span.get_x(), span.get_x() + span.get_width()) == pytest.approx((t[0] - (t[1] - t[0]), t[skip - 1]))
    assert p[1, methods.index("hmmr")].get_lines()[1].get_xydata().size  # hmmr overcommits: its jumps marked
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == ["velocity x", "velocity y", "velocity z", f"first {skip} steps (not counted)",
                      f"a jump of at least {JUMP_MARK:g} x the mean demo speed"]


def _gap_points(ax, method):
    """The seeds' markers and the fitted line drawn in ``method``'s colour on ``ax``."""
    mine = own_lines(ax, method)
    dots = [ln for ln in mine if ln.get_marker() == "o"]
    fits = [ln for ln in mine if ln.get_marker() in ("None", "", None) and ln.get_linestyle() == "-"]
    return dots, fits


@pytest.mark.slow
def test_the_switch_gap_figure_draws_every_seed_and_its_line(small_run, table_figures):
    from hmmr_bullet.experiments.decision import summarise_decision

    res, _, methods, fig, p = _one_row_table_figure(small_run, table_figures, "v_shape_switch_gap.png")
    sc = res.scenario("v_shape")
    entries = legend_entries(fig)
    assert {"a seed", "boundary 2", "window the paper swept", "least-squares line"} == set(entries)
    for c, r in enumerate(summarise_decision(res.decision, res.sweep, "v_shape", methods)):
        ax, m = p[0, c], r["method"]
        assert ax.get_title().startswith(f"{m} (") and ax.get_xlabel() == "n_right − n_left (frames)"
        assert ax.get_ylabel() == ("switch point x (units)" if c == 0 else "")
        (dots,), fits = _gap_points(ax, m)
        want = np.array([(g, x) for _, g, x in r["per_seed"] if g is not None and x is not None])
        np.testing.assert_allclose(dots.get_xydata(), want)  # every seed's (gap, switch point)
        assert len(want) == r["switch_found"] == res.config.sweep_seeds
        (line,) = fits
        g = line.get_xdata()
        np.testing.assert_allclose(g, [want[:, 0].min(), want[:, 0].max()])
        np.testing.assert_allclose(line.get_ydata(), r["intercept"] + r["slope"] * g)
        assert f"r = {r['r']:.2f}" in ax.get_title()
        # boundary and window drawn at their switch-point values
        flat = sorted(ln.get_ydata()[0] for ln in ax.get_lines() if to_hex(ln.get_color()) == "#000000")
        assert flat == [sc.sweep.window[0], sc.sweep.boundary, sc.sweep.window[1]]


def test_the_switch_gap_figure_labels_every_column_and_draws_no_line_without_spread(tmp_path, drawn_figures,
                                                                                    scenario_dir):
    from hmmr_bullet.output.figures import switch_gap_figure

    sc = Scenario.load(scenario_dir / "trident.toml")
    methods = ["gmm", "calinon", "hmmr", "bcf", "hmmr_delayed"]
    summary = [{"method": m, "per_seed": [(s, 0.0 if m == "gmm" else float(s), 0.1 * s) for s in range(4)],
                "slope": None if m == "gmm" else 0.1, "intercept": None if m == "gmm" else 0.0,
                "r": None if m == "gmm" else 1.0} for m in methods]
    switch_gap_figure(sc, summary, tmp_path / "gap.png")
    fig = drawn_figures["gap.png"]
    check_written(tmp_path / "gap.png", fig)
    p = panels(fig)
    assert sorted(p) == [(0, 0), (0, 1), (0, 2), (1, 0), (1, 1)]  # 5 methods: 2 x 3, the last hidden
    for (row, col), ax in p.items():
        m = methods[3 * row + col]
        # every column's lowest panel names the x axis and shows its ticks, with the unit
        lowest = row == 1 or col == 2
        assert (ax.get_xlabel() == "n_right − n_left (frames)") == lowest
        assert ax.xaxis.get_major_ticks()[0].label1.get_visible() == lowest
        dots, fits = _gap_points(ax, m)
        assert len(dots) == 1 and len(fits) == (0 if m == "gmm" else 1)
    assert p[0, 0].get_title() == "gmm (4 seeds)\nno line: no spread"
    assert p[0, 0].get_ylabel() == "switch point x (units)"


def _terminal() -> tuple[int, int]:
    """A pseudo-terminal of 100 x 30 characters (a fresh pty has 0 columns, and tqdm then
    draws nothing): ``(master, slave)`` file descriptors."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))
    return master, slave


def _shown(master: int) -> str:
    """What the terminal ``master`` showed, once every writer has closed its side."""
    shown = b""
    while True:
        ready, _, _ = select.select([master], [], [], 60)
        if not ready:
            break
        try:
            chunk = os.read(master, 4096)
        except OSError:  # the writer closed the terminal
            break
        if not chunk:
            break
        shown += chunk
    os.close(master)
    return shown.decode(errors="replace")


def test_progress_bar_on_a_terminal_and_not_in_a_pipe(tmp_path, capsys, monkeypatch):
    """A real process with stderr on a terminal shows the bar; the same command in a pipe (this
    process's captured stderr, the same check as a child's) writes nothing to stderr, and with
    ``--no-progress`` on a terminal shows none."""
    argv = ["compare", "v_shape", "--method", "gmm", "--seeds", "2", "--out", str(tmp_path)]
    master, slave = _terminal()
    proc = subprocess.Popen([sys.executable, "-m", "hmmr_bullet", *argv], stdout=subprocess.DEVNULL, stderr=slave,
                            stdin=subprocess.DEVNULL)
    os.close(slave)
    shown = _shown(master)
    assert proc.wait(timeout=60) == 0, shown
    # the bar counts seeds; tqdm skips a redraw within 0.1 s of the last one, and the second
    # seed (no imports left to pay) can finish that fast, so 1/2 or 2/2 is what must show
    assert "compare v_shape" in shown and re.search(r"\b[12]/2\b", shown), shown

    capsys.readouterr()
    assert main(argv) == 0
    piped = capsys.readouterr()
    assert piped.err == "" and "wrote" in piped.out

    master, slave = _terminal()
    with open(slave, "w", encoding="utf-8") as tty:
        assert tty.isatty()
        monkeypatch.setattr(sys, "stderr", tty)
        code = main(argv + ["--no-progress"])
        monkeypatch.undo()
    assert code == 0 and "compare v_shape" not in _shown(master)
    assert "wrote" in capsys.readouterr().out


def test_a_dollar_in_a_user_s_names_is_drawn_as_written(tmp_path, drawn_figures):
    """Type names, units and file names are the user's: matplotlib read ``$...$`` in them as
    mathtext and failed on it after the CSV was written (a half-written result set)."""
    from hmmr_bullet import TrajectoryModel
    from hmmr_bullet.output import figures, push_figures

    name = r"$\foo{$"
    d = Scenario.load("v_shape").demonstrations(0)
    model = TrajectoryModel(4, random_state=0).fit(d.positions, dt=d.dt).save(tmp_path / f"{name}.npz")
    out = tmp_path / "o"
    assert main(["reproduce", "--model", str(model), "--start", "2", "1", "--method", "hmmr", "--out", str(out)]) == 0
    fig = drawn_figures["trajectory.png"]
    check_written(out / "trajectory.png", fig)
    assert fig._suptitle.get_text().startswith(f"{name}.npz") and not fig._suptitle.get_parse_math()
    # every figure is drawn so, whoever names what is in it
    drawers = {getattr(m, n) for m in (figures, push_figures) for n in dir(m)
               if n.endswith("_figure") and n != "save_figure"}
    assert len(drawers) == 11 and all(getattr(f, "literal_text", False) for f in drawers)


def test_a_registered_rule_gets_a_colour_of_its_own():
    """Rules a user registers were all black: two of them could not be told apart."""
    from hmmr_bullet.core.activation import RULES, SHIPPED, Calinon, register

    shipped = [method_colour(r.name) for r in SHIPPED]
    added = [register(type(f"Mine{k}", (Calinon,), {"name": f"mine_{k}"})).name for k in range(6)]
    try:
        colours = [method_colour(m) for m in added]
        assert to_hex(colours[5]) == "#000000"  # past the spare colours
        others = shipped + list(TYPE_COLOURS)
        # told apart from every method's and type's colour, and from one another, as the shipped
        # methods are from one another (CIE76 Delta E, at least 21 among them)
        assert min(_delta_e(a, b) for i, a in enumerate(shipped) for b in shipped[i + 1:]) > 20
        assert min(_delta_e(c, o) for c in colours[:5] for o in others + [c2 for c2 in colours[:5] if c2 != c]) > 20
    finally:
        for m in added:
            del RULES[m]


def _delta_e(a, b) -> float:
    """CIE76 colour difference of two matplotlib colours (sRGB, D65)."""
    def lab(c):
        rgb = np.array(to_rgb(c))
        lin = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
        xyz = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]]) @ lin
        f = np.cbrt(xyz / [0.95047, 1.0, 1.08883])
        f = np.where(xyz / [0.95047, 1.0, 1.08883] > 216 / 24389, f, (24389 / 27 * xyz / [0.95047, 1.0, 1.08883] + 16) / 116)
        return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])
    return float(np.linalg.norm(lab(a) - lab(b)))
