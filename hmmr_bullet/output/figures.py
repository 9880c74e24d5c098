"""Figures in the paper's style. Uses matplotlib's non-interactive Agg backend."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless by default: never open a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.legend_handler import HandlerTuple  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Ellipse, Patch  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from ..core import metrics  # noqa: E402
from ..core.metrics import OVERCOMMIT_SKIP, type_distances, velocity_jumps  # noqa: E402
from ..experiments.stats import wilson  # noqa: E402
from .figure_layout import (MIN_WIDTH, figure_title, first_in_row, legend_grid, method_bands, method_grid,  # noqa: E402
                            row_major, save_figure)
from .figure_style import TYPE_COLOURS, literal_text, method_colour  # noqa: E402
# the pool draws every figure by its name in this module
from .push_figures import push_success_figure, pushed_runs_figure  # noqa: E402,F401

#: one per start: no plain dashes, the expected paths' style (black, thin), and no two alike
START_STYLES = ("-", ":", "-.", (0, (3, 1, 1, 1, 1, 1)), (0, (4, 1.5)), (0, (6, 1.5, 1, 1.5)))
STATE_COLOUR = "#333333"  # a grey darker than the demonstrations': no method's colour
DEMO_ALPHA = 0.45
# a panel title of the fixed-layout figures: at the panel's top (no panel has ticks there), not
# placed by matplotlib, which measures every panel's extent for it when the figure is drawn
PANEL_TITLE = dict(fontsize=10, y=1.0)


def _spatial_axes(D: int) -> tuple[int, int]:
    """The two coordinates a path is drawn on: (x, y) in 2-D; in 3-D (y, z), where the S
    shapes and most arm motions spread."""
    return (0, 1) if D == 2 else (1, 2)


def _ellipses(ax, model, axes: tuple[int, int]) -> None:
    """Each HMM state as covariance ellipses of its position block (1 and 2 sigma) and its
    centre, on the coordinates ``axes``."""
    a, b = axes
    for mean, cov in zip(model.means_, model.covars_):
        c = cov[np.ix_([a, b], [a, b])]
        vals, vecs = np.linalg.eigh(c)
        angle = np.degrees(np.arctan2(vecs[1, 1], vecs[0, 1]))
        for k, alpha, lw in ((1, 0.8, 0.8), (2, 0.45, 0.6)):
            w, h = 2 * k * np.sqrt(np.maximum(vals[::-1], 0))
            ax.add_patch(Ellipse((mean[a], mean[b]), w, h, angle=angle, fill=False, lw=lw, alpha=alpha,
                                 color=STATE_COLOUR, zorder=2))
        ax.plot(mean[a], mean[b], "o", color=STATE_COLOUR, ms=2.5, zorder=3)


def _draw_demos(top, bottom, demos, axes: tuple[int, int]) -> None:
    """Demonstrations, light by type: their paths on ``top``, their speed over time on ``bottom``."""
    a, b = axes
    for x, v, lab in zip(demos.positions, demos.velocities, demos.labels):
        colour = TYPE_COLOURS[lab % len(TYPE_COLOURS)]
        top.plot(x[:, a], x[:, b], color=colour, lw=0.7, alpha=DEMO_ALPHA, zorder=1)
        bottom.plot(np.arange(len(v)) * demos.dt, np.linalg.norm(v, axis=1), color=colour, lw=0.6, alpha=DEMO_ALPHA,
                    zorder=1)


def _label_columns(axs, methods, axes: tuple[int, int], units: str) -> None:
    """Titles, labels with units, equal aspect for paths and one speed scale for the
    one-column-per-method figures (:func:`~hmmr_bullet.output.figure_layout.method_grid`)."""
    a, b = axes
    for c, m in enumerate(methods):
        axs[0, c].set_title(m, **PANEL_TITLE)
        axs[0, c].set_aspect("equal", adjustable="datalim")
        axs[0, c].set_xlabel(f"{'xyz'[a]} ({units})")
        axs[1, c].set_xlabel("t (s)")
        if c:
            axs[1, c].sharey(axs[1, 0])
        if first_in_row(c):
            axs[0, c].set_ylabel(f"{'xyz'[b]} ({units})")
            axs[1, c].set_ylabel(f"speed ({units}/s)")


def _demo_handles(type_names) -> list:
    """The legend entries of the demonstrations, one per type."""
    return [Line2D([], [], color=TYPE_COLOURS[k % len(TYPE_COLOURS)], lw=1.5, alpha=DEMO_ALPHA,
                   label=f"demonstrations: {t}") for k, t in enumerate(type_names)]


def _legend_handles(type_names, starts, extra=()):
    h = _demo_handles(type_names)
    h += [Line2D([], [], color="k", ls="--", lw=1.0, label="expected (noise-free)")] if "expected" in extra else []
    h += [Line2D([], [], color=STATE_COLOUR, marker="o", ls="none", ms=4, label="HMM states (1, 2 sigma)")]
    h += [Line2D([], [], color="0.25", ls=START_STYLES[i % len(START_STYLES)], lw=1.8, label=f"start {s}")
          for i, s in enumerate(starts)]
    return h


@literal_text
def reproduce_figure(result, path: str | Path) -> Path:
    """One column per method: the paths (upper row; demonstrations light by type, expected
    dashed, HMM states as covariance ellipses, reproductions in the method's colour with one
    line style per start) and the speed over time (lower row)."""
    sc, demos, model = result.scenario, result.demos, result.model
    methods = list(result.rollouts)
    M = len(methods)
    a, b = _spatial_axes(sc.dim)
    handles = _legend_handles(sc.type_names, [s.name for s in sc.starts], ("expected",))
    fig, axs, ncol = method_grid(M, column=2.7, band=4.32, left=0.6, right=0.1, top=0.58, bottom=0.55, wgap=0.42,
                                 hgap=0.55, legend_entries=len(handles), height_ratios=(1.6, 1.0))
    expected = [sc.expected(k) for k in range(len(sc.types))]
    for c, m in enumerate(methods):
        top, bottom = axs[0, c], axs[1, c]
        _draw_demos(top, bottom, demos, (a, b))
        for e in expected:
            top.plot(e[:, a], e[:, b], color="k", lw=0.9, ls="--", zorder=4)
        _ellipses(top, model, (a, b))
        roll = result.rollouts[m]
        for n in range(len(sc.starts)):
            ls = START_STYLES[n % len(START_STYLES)]
            top.plot(roll.x[n, :, a], roll.x[n, :, b], color=method_colour(m), lw=1.8, ls=ls, zorder=5)
            bottom.plot(roll.t, np.linalg.norm(roll.xdot[n], axis=1), color=method_colour(m), lw=1.4, ls=ls, zorder=5)
    _label_columns(axs, methods, (a, b), sc.units)
    fig.legend(handles=handles, loc="lower center", ncol=ncol, fontsize=8, frameon=False)
    figure_title(fig, f"{sc.name}, seed {result.seed}: reproductions per method (colour), one line style per start")
    return save_figure(fig, path)


@literal_text
def sim_figure(title: str, robot: str, runs: list, path: str | Path) -> Path:
    """Small multiples of a robot run, one column per method: the end-effector paths against
    the expected ones (upper row, on the two workspace axes with the widest spread, equal
    aspect) and the error over time, one line per start (lower row, mm; µm when every error is
    below 0.1 mm): the distance to the expected point of the same instant, so a path on the
    expected one but late shows an error too; each lower panel's title gives the RMS per
    coordinate of each start (the paper's Table 1 measure, ``rms_expected_coord_m`` in sim.csv).

    ``runs``: :class:`~hmmr_bullet.experiments.arm_runs.Run` objects. Without an expected
    trajectory (``sim --model``) the error is against the commanded path.
    """
    methods = list(dict.fromkeys(r.plan.method for r in runs))
    starts = list(dict.fromkeys(r.plan.start for r in runs))
    allpts = np.vstack([r.achieved for r in runs])
    ax_ids = sorted(np.argsort(np.ptp(allpts, axis=0))[-2:])
    names = [f"{'xyz'[a]} (m)" for a in ax_ids]
    M = len(methods)
    fig, axs, ncol = method_grid(M, column=2.9, band=4.35, left=1.0, right=0.1, top=0.5, bottom=0.6, wgap=0.5,
                                 hgap=0.85, legend_entries=2 + len(starts))
    lo, hi = allpts[:, ax_ids].min(0), allpts[:, ax_ids].max(0)
    pad = 0.05 * (hi - lo).max()
    against = "expected" if all(r.expected is not None for r in runs) else "commanded"
    refs = {id(r): r.expected if r.expected is not None else r.commanded for r in runs}
    errors = {id(r): np.linalg.norm(r.achieved - refs[id(r)], axis=1) for r in runs}
    # a run that only tracks its commanded path is off by micrometres: mm ticks would read 0.000x
    unit, per_m = ("mm", 1000.0) if max(e.max() for e in errors.values()) >= 1e-4 else ("µm", 1e6)
    for c, m in enumerate(methods):
        top, bottom = axs[0, c], axs[1, c]
        for r in (r for r in runs if r.plan.method == m):
            ls = START_STYLES[starts.index(r.plan.start) % len(START_STYLES)]
            ref = refs[id(r)]
            top.plot(ref[:, ax_ids[0]], ref[:, ax_ids[1]], color="k", lw=0.9, ls="--", zorder=3)
            top.plot(r.achieved[:, ax_ids[0]], r.achieved[:, ax_ids[1]], color=method_colour(m), lw=1.6, ls=ls)
            bottom.plot(r.t, errors[id(r)] * per_m, color=method_colour(m), lw=1.3, ls=ls)
        rms = [metrics.rms_per_coordinate(r.achieved, refs[id(r)]) * per_m
               for r in sorted((r for r in runs if r.plan.method == m), key=lambda r: starts.index(r.plan.start))]
        bottom.set_title(f"RMS per coordinate ({unit})\n{' / '.join(f'{v:.3g}' for v in rms)}", **{**PANEL_TITLE,
                                                                                                "fontsize": 8})
        top.set_title(m, **PANEL_TITLE)
        top.set_xlim(lo[0] - pad, hi[0] + pad)
        top.set_ylim(lo[1] - pad, hi[1] + pad)
        top.set_aspect("equal", adjustable="box")
        top.set_xlabel(names[0])
        bottom.set_xlabel("t (s)")
        if c:
            bottom.sharey(axs[1, 0])
        if first_in_row(c):
            top.set_ylabel(names[1])
            bottom.set_ylabel(f"distance to {against}\nat the same t ({unit})")
    achieved = tuple(Line2D([], [], color=method_colour(m), lw=1.6) for m in methods)
    handles = [achieved, Line2D([], [], color="k", ls="--", lw=0.9)]
    labels = ["achieved (the column's method)", against]
    for i, s in enumerate(starts):
        handles.append(Line2D([], [], color="0.3", ls=START_STYLES[i % len(START_STYLES)], lw=1.6))
        labels.append(f"start {s}")
    # row by row: the starts in the order of the RMS titles
    fig.legend(row_major(handles, ncol), row_major(labels, ncol), loc="lower center", ncol=ncol, fontsize=8,
               frameon=False, handler_map={tuple: HandlerTuple(ndivide=None, pad=0)})
    figure_title(fig, f"{title}: end effector on {robot} in PyBullet (colour: method)")
    return save_figure(fig, path)


@literal_text
def compare_figure(sc, summary: list[dict], path: str | Path) -> Path:
    """``compare``: per start point (one panel each), the success rate of every method over
    the seeds with its 95 % Wilson interval, and the share of runs that switched type."""
    starts = [s.name for s in sc.starts]
    methods = list(dict.fromkeys(r["method"] for r in summary))
    fig, axs = plt.subplots(1, len(starts), figsize=(2.2 + 1.9 * len(starts), 3.4), layout="constrained",
                            squeeze=False, sharey=True)
    for ax, st in zip(axs[0], starts):
        for i, m in enumerate(methods):
            r = next(r for r in summary if r["start"] == st and r["method"] == m)
            n = r["n_seeds"]
            k = round(r["success_rate"] * n)
            lo, hi = wilson(k, n)
            ax.bar(i, r["success_rate"], color=method_colour(m), width=0.75)
            ax.errorbar(i, r["success_rate"], yerr=[[r["success_rate"] - lo], [hi - r["success_rate"]]], color="k",
                        capsize=2, lw=0.8)
            if r["switch_rate"] > 0:  # a cross at 0 would read as a tick mark
                ax.plot(i, r["switch_rate"], "x", color="k", ms=5)
        ax.set_xticks(range(len(methods)), methods, rotation=60, ha="right", fontsize=7)
        intended = next(s.expect or "any" for s in sc.starts if s.name == st)
        ax.set_title(f"{st} ({intended})", fontsize=9)
        ax.set_ylim(0, 1.05)
    axs[0, 0].set_ylabel(f"share of {summary[0]['n_seeds']} seeds")
    fig.legend(handles=[Patch(color="0.6", label="success (95 % Wilson interval)"),
                        Line2D([], [], marker="x", ls="none", color="k", label="switched type (where any did)")],
               loc="outside lower center", ncol=2, fontsize=8, frameon=False)
    fig.suptitle(f"{sc.name}: success per start point and method (the intended type, no switch, and at rest "
                 f"near its goal)", fontsize=10)
    return save_figure(fig, path)


def _type_cmap(n: int):
    return ListedColormap([TYPE_COLOURS[k % len(TYPE_COLOURS)] for k in range(n)])


def _type_legend(ax, sc, extra=()) -> None:
    """The colour of each of ``sc``'s types as ``ax``'s legend, followed by the ``extra``
    handles (the panel's own labelled lines: an axes holds one legend, so they share it)."""
    ax.legend(handles=[*(Patch(color=TYPE_COLOURS[k % len(TYPE_COLOURS)], label=t.name)
                         for k, t in enumerate(sc.types)), *extra],
              fontsize=7, loc="upper right", title="type produced", title_fontsize=7)


@literal_text
def decision_map_figure(sc, demos, xs: np.ndarray, ys: np.ndarray, types: dict, path: str | Path) -> Path:
    """Per method, the type reproduced from each start of a grid (``types[m]``: (len(ys), len(xs))
    type indices), with the demonstrations (black) and the scenario's start points (crosses);
    at most four methods side by side."""
    M = len(types)
    cols, bands = method_bands(M)
    width = max(3.3 * cols, MIN_WIDTH)
    fig, grid = plt.subplots(bands, cols, figsize=(width, 3.3 * bands + 0.9), layout="constrained", squeeze=False)
    for ax in grid.flat[M:]:
        ax.set_visible(False)
    start = dict(marker="X", ls="none", color="k", mec="w", mew=0.8, ms=8)
    cmap = _type_cmap(len(sc.types))
    step = (xs[1] - xs[0]) / 2, (ys[1] - ys[0]) / 2
    extent = (xs[0] - step[0], xs[-1] + step[0], ys[0] - step[1], ys[-1] + step[1])
    for c, (ax, (m, t)) in enumerate(zip(grid.flat, types.items())):
        ax.imshow(t, origin="lower", extent=extent, cmap=cmap, vmin=-0.5, vmax=len(sc.types) - 0.5,
                  interpolation="nearest", aspect="auto")
        for x in demos.positions:
            ax.plot(*x.T, color="k", lw=0.6, alpha=0.7)
        ax.plot(*np.array([s.point for s in sc.starts]).T, **start)
        ax.set_title(m, fontsize=9)
        ax.set_xlabel(f"start x ({sc.units})")
        ax.set_xlim(extent[:2])
        ax.set_ylim(extent[2:])
        if first_in_row(c):
            ax.set_ylabel(f"start y ({sc.units})")
    handles = [*(Patch(color=TYPE_COLOURS[k % len(TYPE_COLOURS)], label=f"type produced: {t.name}")
                 for k, t in enumerate(sc.types)),
               Line2D([], [], color="k", lw=0.6, alpha=0.7, label="demonstrations"),
               Line2D([], [], **start, label="the scenario's start points")]
    fig.legend(handles=handles, loc="outside lower center", ncol=legend_grid(len(handles), width)[0], fontsize=8,
               frameon=False)
    fig.suptitle(f"{sc.name}: which type each method reproduces from each start point\n({len(xs)} x {len(ys)} grid "
                 f"of starts)", fontsize=10)
    return save_figure(fig, path)


@literal_text
def switch_point_figure(sc, values: np.ndarray, types: dict, seeds: list[int], paper: dict,
                        path: str | Path) -> Path:
    """Per method, the type produced (colour) against the swept start coordinate (x axis)
    for each seed (rows); the paper's switch points as lines, and the ``[sweep]`` window
    (the starts decision accuracy counts) as dotted lines."""
    M = len(types)
    fig, axs = plt.subplots(M, 1, figsize=(9.0, 1.0 + 0.9 * M * max(1.0, len(seeds) / 8)), layout="constrained",
                            squeeze=False, sharex=True)
    cmap = _type_cmap(len(sc.types))
    step = (values[1] - values[0]) / 2 if len(values) > 1 else 0.5
    axis = "xyz"[sc.sweep.axis]
    for ax, (m, t) in zip(axs[:, 0], types.items()):
        ax.imshow(t, origin="lower", aspect="auto", cmap=cmap, vmin=-0.5, vmax=len(sc.types) - 0.5,
                  extent=(values[0] - step, values[-1] + step, -0.5, len(seeds) - 0.5), interpolation="nearest")
        if sc.sweep.window is not None:
            for i, edge in enumerate(sc.sweep.window):
                ax.axvline(edge, color="k", lw=1.0, ls=":", label=_window_label(sc) if i == 0 else None)
        if m in paper:
            ax.axvline(paper[m], color="k", lw=1.6, ls="--", label=f"paper: {paper[m]}")
            if ax is not axs[0, 0]:  # the first panel's paper line goes into its type legend
                ax.legend(fontsize=7, loc="upper right")
        ax.set_yticks(range(len(seeds)), [str(s) for s in seeds], fontsize=6)
        ax.set_ylabel(f"{m}\nseed", fontsize=8)
    axs[-1, 0].set_xlabel(f"start {axis} ({sc.units}; the other coordinates those of '{sc.sweep.base}')")
    _type_legend(axs[0, 0], sc, extra=axs[0, 0].get_legend_handles_labels()[0])
    fig.suptitle(f"{sc.name}: type produced against the start point, per seed", fontsize=10)
    return save_figure(fig, path)


def _window_label(sc) -> str:
    """The legend entry of a ``[sweep]`` window."""
    return "window the paper swept" if sc.experiments.paper_switch_point else "counted window"


@literal_text
def switch_gap_figure(sc, summary: list[dict], path: str | Path) -> Path:
    """Per method (one panel each, in its colour), each seed's switch point along the
    ``[sweep]`` line against ``n_high - n_low``, how many frames longer the first state of
    the high type lasts than the low type's, with the fitted line and Pearson's r; the
    boundary dashed and the window dotted. ``summary``: rows of
    :func:`~hmmr_bullet.experiments.decision.summarise_decision`."""
    sw = sc.sweep
    M = len(summary)
    rows = -(-M // 4)
    cols = -(-M // rows)
    fig, axs = plt.subplots(rows, cols, figsize=(2.6 * cols + 0.6, 2.5 * rows + 0.9), layout="constrained",
                            squeeze=False, sharex=True, sharey=True)
    ax_name = "xyz"[sw.axis]
    handles = [Line2D([], [], color="0.5", marker="o", ls="none", ms=4, mec="k", mew=0.4, label="a seed"),
               Line2D([], [], color="k", lw=1.0, ls="--", label=f"boundary {sw.boundary:g}")]
    if sw.window is not None:
        handles.append(Line2D([], [], color="k", lw=1.0, ls=":", label=_window_label(sc)))
    handles.append(Line2D([], [], color="0.3", lw=1.4, label="least-squares line"))
    for ax, r in zip(axs.flat, summary):
        m = r["method"]
        pts = np.array([(g, x) for _, g, x in r["per_seed"] if g is not None and x is not None], float).reshape(-1, 2)
        ax.plot(pts[:, 0], pts[:, 1], "o", color=method_colour(m), ms=4, mec="k", mew=0.4)
        ax.axhline(sw.boundary, color="k", lw=1.0, ls="--")
        if sw.window is not None:
            for edge in sw.window:
                ax.axhline(edge, color="k", lw=1.0, ls=":")
        if r["slope"] is not None:
            g = np.array([pts[:, 0].min(), pts[:, 0].max()])
            ax.plot(g, r["intercept"] + r["slope"] * g, color=method_colour(m), lw=1.4)
            fit = f"r = {r['r']:.2f}, {r['slope']:+.3f} {sc.units}/frame"
        else:
            fit = "no line: no spread"
        ax.set_title(f"{m} ({len(pts)} seeds)\n{fit}", fontsize=9)
    for ax in axs.flat[M:]:
        ax.set_visible(False)
    for k, ax in enumerate(axs.flat[:M]):
        if k + cols >= M:  # nothing drawn below it: its column's axis is labelled here
            ax.tick_params(labelbottom=True)
            ax.set_xlabel(f"n_{sw.high_type} − n_{sw.low_type} (frames)", fontsize=8)
    for ax in axs[:, 0]:
        ax.set_ylabel(f"switch point {ax_name} ({sc.units})", fontsize=8)
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.suptitle(f"{sc.name}: each seed's switch point against the first states' durations "
                 f"(1 / (1 − a_ii), of the state each type starts in)", fontsize=10)
    return save_figure(fig, path)


@literal_text
def crossing_figure(sc, x: np.ndarray, label: str, path: str | Path) -> Path:
    """A reproduction that changes type after a crossing: the path against the types'
    paths, and its distance to each type over time (the paper's Fig. 3)."""
    paths = [t.dense() for t in sc.types]
    d = type_distances(x, paths)
    D = x.shape[1]
    fig = plt.figure(figsize=(11.0, 4.5), layout="constrained")
    ax3 = fig.add_subplot(1, 2, 1, projection="3d" if D == 3 else None)
    ax = fig.add_subplot(1, 2, 2)
    for k, (t, p) in enumerate(zip(sc.types, paths)):
        c = TYPE_COLOURS[k % len(TYPE_COLOURS)]
        ax3.plot(*p.T, color=c, lw=2.5, alpha=0.8, label=f"type {t.name}")
        ax.plot(np.arange(len(x)) * sc.tau, d[:, k], color=c, lw=2.0, label=f"distance to {t.name}")
    ax3.plot(*x.T, color=method_colour("gmm"), lw=1.8, label=label)
    ax3.plot(*x[0], "o", color="k", mec="w", mew=0.8, ms=7, label="its start")
    ax3.legend(fontsize=7)
    ax3.set_title("reproduction against the types' paths")
    for j, set_label in enumerate((ax3.set_xlabel, ax3.set_ylabel, getattr(ax3, "set_zlabel", None))[:D]):
        set_label(f"{'xyz'[j]} ({sc.units})")
    for axis in (ax3.xaxis, ax3.yaxis, getattr(ax3, "zaxis", None))[:D]:
        axis.set_major_locator(MaxNLocator(5))  # a 3-D axis seen at a slant: fewer ticks, none overlapping
    ax.set_xlabel("t (s)")
    ax.set_ylabel(f"nearest distance ({sc.units})")
    ax.set_title("closer to one type, then the other: a switch")
    ax.legend(fontsize=7)
    fig.suptitle(f"{sc.name}: {label} changes type after the crossing (the paper's Fig. 3)", fontsize=10)
    return save_figure(fig, path)


#: the velocity's axes in the overcommit figure (the method's colour is the panel's)
_AXIS_STYLES = ("-", "--", ":")
#: a jump marked in the overcommit figure: a step's velocity change of at least half the mean
#: demonstration speed, the same mark for every method (one relative to each method's largest
#: marked a smooth method's ripples)
JUMP_MARK = 0.5


@literal_text
def overcommit_figure(sc, rollouts: dict, n: int, mean_speed: float, path: str | Path) -> Path:
    """Velocity profiles from start ``n``, a column per method (the paper's Fig. 5): the
    velocity per axis (upper panel, a line style per axis) and the jump per step over the mean
    demonstration speed (lower panel, one scale for every method), with its jumps of at least
    :data:`JUMP_MARK` marked after the first steps from rest, which the overcommit measure does
    not count (shaded); the lower title gives the method's overcommit."""
    methods, D, skip = list(rollouts), sc.dim, OVERCOMMIT_SKIP
    jump = dict(marker="v", ls="none", color="k", mec="w", mew=0.8, ms=7, zorder=6)
    span = dict(color="0.88", lw=0, zorder=0)
    handles = [*(Line2D([], [], color="0.3", lw=1.2, ls=_AXIS_STYLES[d], label=f"velocity {'xyz'[d]}")
                 for d in range(D)),
               Patch(**span, label=f"first {skip} steps (not counted)"),
               Line2D([], [], **jump, label=f"a jump of at least {JUMP_MARK:g} x the mean demo speed")]
    fig, axs, ncol = method_grid(len(methods), column=2.9, band=4.0, left=0.85, right=0.1, top=0.58, bottom=0.55,
                                 wgap=0.55, hgap=0.8, legend_entries=len(handles))
    for c, m in enumerate(methods):
        roll, top, bottom = rollouts[m], axs[0, c], axs[1, c]
        for d in range(D):
            top.plot(roll.t, roll.xdot[n, :, d], color=method_colour(m), lw=1.2, ls=_AXIS_STYLES[d])
        j = velocity_jumps(roll.xdot[n], mean_speed)  # j[k]: from step k to k + 1
        bottom.plot(roll.t[1:], j, color=method_colour(m), lw=1.2)
        marked = np.flatnonzero(j[skip:] >= JUMP_MARK) + skip
        bottom.plot(roll.t[marked + 1], j[marked], **jump)
        for ax in (top, bottom):
            ax.axvspan(roll.t[0], roll.t[min(skip, len(roll.t) - 1)], **span)
            ax.set_xlabel("t (s)")
        top.set_title(m, **PANEL_TITLE)
        bottom.set_title(f"overcommit {metrics.overcommit(roll.xdot[n], mean_speed):.2f}", **{**PANEL_TITLE,
                                                                                            "fontsize": 8})
        if c:
            top.sharey(axs[0, 0])
            bottom.sharey(axs[1, 0])
        if first_in_row(c):
            top.set_ylabel(f"velocity ({sc.units}/s)")
            bottom.set_ylabel("jump / mean demo speed (1)")
    fig.legend(handles=handles, loc="lower center", ncol=ncol, fontsize=8, frameon=False)
    figure_title(fig, f"{sc.name}, start '{sc.starts[n].name}': overcommitting, per method (the paper's Fig. 5)")
    return save_figure(fig, path)


def _states_over_time(ax, model) -> None:
    """Each HMM state of a 1-D model as its position's mean (a line) and 1 and 2 sigma (bands)."""
    for mean, cov in zip(model.means_, model.covars_):
        sd = np.sqrt(max(cov[0, 0], 0.0))
        for k, alpha in ((1, 0.12), (2, 0.06)):
            ax.axhspan(mean[0] - k * sd, mean[0] + k * sd, color=STATE_COLOUR, alpha=alpha, lw=0, zorder=0)
        ax.axhline(mean[0], color=STATE_COLOUR, lw=0.6, ls=":", zorder=2)


@literal_text
def model_figure(model, rollouts: dict, path: str | Path, title: str = "", demos=None) -> Path:
    """Reproductions of a saved model from one start (``reproduce --model``), one column per
    method: the path with the HMM states as covariance ellipses (and the demonstrations, if
    given, light by type), and the speed over time. A 1-D model's path is drawn over time,
    its states as bands of 1 and 2 sigma."""
    D = model.n_dim_
    methods = list(rollouts)
    M = len(methods)
    a, b = _spatial_axes(D) if D > 1 else (0, 0)
    states = "HMM states (mean; 1, 2 sigma bands)" if D == 1 else "HMM states (1, 2 sigma)"
    handles = [Line2D([], [], color=STATE_COLOUR, marker="o" if D > 1 else None, ls="none" if D > 1 else ":",
                      ms=4, label=states),
               Line2D([], [], color="k", marker="x", ls="none", ms=7, mew=2, label="start")]
    if demos is not None:
        handles = _demo_handles(demos.type_names) + handles
    # a saved model's units are the user's: room for ticks as wide as "-1000"
    fig, axs, ncol = method_grid(M, column=2.9, band=4.32, left=0.85, right=0.1, top=0.58, bottom=0.55, wgap=0.6,
                                 hgap=0.55, legend_entries=len(handles), height_ratios=(1.6, 1.0))
    for c, m in enumerate(methods):
        top, bottom = axs[0, c], axs[1, c]
        roll = rollouts[m]
        if D == 1:  # the path over time
            if demos is not None:
                for x, v, lab in zip(demos.positions, demos.velocities, demos.labels):
                    colour = TYPE_COLOURS[lab % len(TYPE_COLOURS)]
                    t = np.arange(len(x)) * demos.dt
                    top.plot(t, x[:, 0], color=colour, lw=0.7, alpha=DEMO_ALPHA, zorder=1)
                    bottom.plot(t, np.abs(v[:, 0]), color=colour, lw=0.6, alpha=DEMO_ALPHA, zorder=1)
            _states_over_time(top, model)
            top.plot(roll.t, roll.x[0, :, 0], color=method_colour(m), lw=1.8, zorder=5)
            top.plot(roll.t[0], roll.x[0, 0, 0], "x", color="k", ms=7, mew=2, zorder=6)
        else:
            if demos is not None:
                _draw_demos(top, bottom, demos, (a, b))
            _ellipses(top, model, (a, b))
            top.plot(roll.x[0, :, a], roll.x[0, :, b], color=method_colour(m), lw=1.8, zorder=5)
            top.plot(roll.x[0, 0, a], roll.x[0, 0, b], "x", color="k", ms=7, mew=2, zorder=6)
        bottom.plot(roll.t, np.linalg.norm(roll.xdot[0], axis=1), color=method_colour(m), lw=1.4)
    _label_columns(axs, methods, (a, b), "units")
    if D == 1:
        for c in range(M):
            axs[0, c].set_aspect("auto")
            axs[0, c].set_xlabel("t (s)")
            if first_in_row(c):
                axs[0, c].set_ylabel("x (units)")
    fig.legend(handles=handles, loc="lower center", ncol=ncol, fontsize=8, frameon=False)
    figure_title(fig, title or "reproductions from a saved model")
    return save_figure(fig, path)
