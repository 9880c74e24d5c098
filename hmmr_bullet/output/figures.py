"""Figures in the paper's style. Uses matplotlib's non-interactive Agg backend."""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless by default: never open a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..atomic import atomic_write  # noqa: E402
from ..core.metrics import type_distances, velocity_jumps  # noqa: E402

# Okabe-Ito, a palette that colour-blind readers can tell apart; one colour per method everywhere
_COLOURS = {"gmm": "#E69F00", "calinon": "#009E73", "hmmr": "#CC79A7", "hmmr_fwdstar": "#D55E00",
            "hmmr_eq3": "#7F7F7F", "hmmr_maxproduct": "#56B4E9", "bcf": "#0072B2"}


def method_colour(method: str) -> str:
    """The colour of ``method`` in every figure (a registered method without its own is black)."""
    return _COLOURS.get(method, "k")
TYPE_COLOURS = ("0.55", "tab:cyan", "tab:olive", "tab:brown")
START_STYLES = ("-", "--", ":", "-.", (0, (5, 1)), (0, (1, 1)))


def _save(fig, path: str | Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return atomic_write(path, buf.getvalue())


def _time_axes(D: int, width: float):
    """Positions (upper row) and velocities (lower row) over time, one column per
    dimension, and a spatial view on the right: (fig, axes[2][D], spatial)."""
    fig = plt.figure(figsize=(width, 7.0), layout="constrained")
    grid = fig.add_gridspec(2, D + 1, width_ratios=[1.0] * D + [1.3])
    axes = [[fig.add_subplot(grid[r, d]) for d in range(D)] for r in range(2)]
    spatial = fig.add_subplot(grid[:, D], projection="3d" if D == 3 else None)
    for d in range(D):
        axes[0][d].set_title(f"position {'xyz'[d]}")
        axes[1][d].set_title(f"velocity {'xyz'[d]}")
        axes[1][d].set_xlabel("t (s)")
    return fig, axes, spatial


def _draw(axes, spatial, t, x, xdot, **style) -> None:
    """One trajectory, ``x`` and ``xdot`` (T, D) at times ``t``, on every panel."""
    label = style.pop("label", None)
    for d in range(x.shape[1]):
        axes[0][d].plot(t, x[:, d], label=label, **style)
        axes[1][d].plot(t, xdot[:, d], **style)
    spatial.plot(*x.T, **style)


def _state_centres(axes, spatial, model, n_steps: int, tau: float, **style) -> None:
    """HMM state centres (red), placed in time at their mean phase."""
    D = model.n_dim_
    t_state = model.phase_ * (n_steps - 1) * tau
    _draw(axes, spatial, t_state, model.means_[:, :D], model.means_[:, D:], ls="none", marker="o", color="red",
          ms=4, zorder=5, **style)


def reproduce_figure(result, path: str | Path) -> Path:
    """Upper row positions, lower row velocities over time (one column per dimension), and a
    spatial view: demonstrations thin, reproductions thick, HMM state centres red dots."""
    sc, demos, model = result.scenario, result.demos, result.model
    D = sc.dim
    fig, axes, spatial = _time_axes(D, 4.2 * D + 5.0)
    t_demo = np.arange(sc.n_steps) * sc.tau
    for x, v, lab in zip(demos.positions, demos.velocities, demos.labels):
        _draw(axes, spatial, t_demo, x, v, color=TYPE_COLOURS[lab % len(TYPE_COLOURS)], lw=0.6, alpha=0.8)
    for k in range(len(sc.types)):  # the expected (noise-free) trajectory of each type
        e = sc.expected(k)
        _draw(axes, spatial, t_demo[1:-1], e[1:-1], np.gradient(e, sc.tau, axis=0)[1:-1], color="k", lw=1.0,
              ls="--", zorder=4, label="expected" if k == 0 else None)
    _state_centres(axes, spatial, model, sc.n_steps, sc.tau)
    for method, roll in result.rollouts.items():
        for n in range(len(sc.starts)):
            _draw(axes, spatial, roll.t, roll.x[n], roll.xdot[n], color=method_colour(method), lw=2.0,
                  ls=START_STYLES[n % len(START_STYLES)], label=method if n == 0 else None)
    axes[0][0].legend(fontsize=8, loc="best")
    starts = ", ".join(f"{s.name}: {START_STYLES[i % len(START_STYLES)]!s}" for i, s in enumerate(sc.starts)
                       if isinstance(START_STYLES[i % len(START_STYLES)], str))
    spatial.set_title(f"{sc.name}: paths (line style = start)\n{starts}", fontsize=9)
    if D == 2:
        spatial.set_aspect("equal", adjustable="datalim")
    fig.suptitle(f"{sc.name}, seed {result.seed}: demonstrations (thin), expected (black dashed), "
                 f"reproductions (thick), HMM state centres (red)")
    return _save(fig, path)


def sim_figure(title: str, robot: str, runs: list, path: str | Path) -> Path:
    """Small multiples of a robot run, one column per method: the end-effector paths against
    the expected ones (upper row, on the two workspace axes with the widest spread, equal
    aspect) and the error over time, one line per start (lower row, mm).

    ``runs``: :class:`~hmmr_bullet.experiments.sim.Run` objects. Without an expected
    trajectory (``sim --model``) the error is against the commanded path.
    """
    methods = list(dict.fromkeys(r.plan.method for r in runs))
    starts = list(dict.fromkeys(r.plan.start for r in runs))
    allpts = np.vstack([r.achieved for r in runs])
    ax_ids = sorted(np.argsort(np.ptp(allpts, axis=0))[-2:])
    names = [f"{'xyz'[a]} (m)" for a in ax_ids]
    M = len(methods)
    fig, axs = plt.subplots(2, M, figsize=(2.9 * M + 0.6, 6.2), layout="constrained", squeeze=False)
    lo, hi = allpts[:, ax_ids].min(0), allpts[:, ax_ids].max(0)
    pad = 0.05 * (hi - lo).max()
    against = "expected" if all(r.expected is not None for r in runs) else "commanded"
    for c, m in enumerate(methods):
        top, bottom = axs[0, c], axs[1, c]
        for r in (r for r in runs if r.plan.method == m):
            ls = START_STYLES[starts.index(r.plan.start) % len(START_STYLES)]
            ref = r.expected if r.expected is not None else r.commanded
            top.plot(ref[:, ax_ids[0]], ref[:, ax_ids[1]], color="k", lw=0.9, ls="--", zorder=3)
            top.plot(r.achieved[:, ax_ids[0]], r.achieved[:, ax_ids[1]], color=method_colour(m), lw=1.6, ls=ls)
            bottom.plot(r.t, np.linalg.norm(r.achieved - ref, axis=1) * 1000.0, color=method_colour(m), lw=1.3,
                        ls=ls)
        top.set_title(m, fontsize=10)
        top.set_xlim(lo[0] - pad, hi[0] + pad)
        top.set_ylim(lo[1] - pad, hi[1] + pad)
        top.set_aspect("equal", adjustable="box")
        top.set_xlabel(names[0])
        bottom.set_xlabel("t (s)")
        if c:
            bottom.sharey(axs[1, 0])
    axs[0, 0].set_ylabel(names[1])
    axs[1, 0].set_ylabel(f"error against {against} (mm)")
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color="k", ls="--", lw=0.9, label=against)]
    handles += [Line2D([], [], color="0.3", ls=START_STYLES[i % len(START_STYLES)], lw=1.6, label=f"start {s}")
                for i, s in enumerate(starts)]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles), fontsize=8, frameon=False)
    fig.suptitle(f"{title}: end effector on {robot} in PyBullet (colour: method)", fontsize=10)
    return _save(fig, path)


def _type_cmap(n: int):
    from matplotlib.colors import ListedColormap

    return ListedColormap([TYPE_COLOURS[k % len(TYPE_COLOURS)] for k in range(n)])


def _type_legend(ax, sc) -> None:
    from matplotlib.patches import Patch

    ax.legend(handles=[Patch(color=TYPE_COLOURS[k % len(TYPE_COLOURS)], label=t.name) for k, t in enumerate(sc.types)],
              fontsize=7, loc="upper right", title="type produced", title_fontsize=7)


def decision_map_figure(sc, demos, xs: np.ndarray, ys: np.ndarray, types: dict, path: str | Path) -> Path:
    """Per method, the type reproduced from each start of a grid (``types[m]``: (len(ys), len(xs))
    type indices), with the demonstrations (black) and the scenario's start points (crosses)."""
    M = len(types)
    fig, axs = plt.subplots(1, M, figsize=(3.3 * M, 3.6), layout="constrained", squeeze=False)
    cmap = _type_cmap(len(sc.types))
    step = (xs[1] - xs[0]) / 2, (ys[1] - ys[0]) / 2
    extent = (xs[0] - step[0], xs[-1] + step[0], ys[0] - step[1], ys[-1] + step[1])
    for ax, (m, t) in zip(axs[0], types.items()):
        ax.imshow(t, origin="lower", extent=extent, cmap=cmap, vmin=-0.5, vmax=len(sc.types) - 0.5,
                  interpolation="nearest", aspect="auto")
        for x in demos.positions:
            ax.plot(*x.T, color="k", lw=0.5, alpha=0.6)
        for s in sc.starts:
            ax.plot(*s.point, "x", color="red", ms=6, mew=1.5)
        ax.set_title(m, fontsize=9)
        ax.set_xlim(extent[:2])
        ax.set_ylim(extent[2:])
    _type_legend(axs[0][-1], sc)
    fig.suptitle(f"{sc.name}: which type each method reproduces from each start point "
                 f"({len(xs)} x {len(ys)} grid; demonstrations black, scenario starts red)", fontsize=10)
    return _save(fig, path)


def switch_point_figure(sc, values: np.ndarray, types: dict, seeds: list[int], paper: dict,
                        path: str | Path) -> Path:
    """Per method, the type produced (colour) against the swept start coordinate (x axis)
    for each seed (rows); the paper's switch points as lines."""
    M = len(types)
    fig, axs = plt.subplots(M, 1, figsize=(9.0, 1.0 + 0.9 * M * max(1.0, len(seeds) / 8)), layout="constrained",
                            squeeze=False, sharex=True)
    cmap = _type_cmap(len(sc.types))
    step = (values[1] - values[0]) / 2 if len(values) > 1 else 0.5
    axis = "xyz"[sc.sweep.axis]
    for ax, (m, t) in zip(axs[:, 0], types.items()):
        ax.imshow(t, origin="lower", aspect="auto", cmap=cmap, vmin=-0.5, vmax=len(sc.types) - 0.5,
                  extent=(values[0] - step, values[-1] + step, -0.5, len(seeds) - 0.5), interpolation="nearest")
        if m in paper:
            ax.axvline(paper[m], color="red", lw=1.5, ls="--", label=f"paper: {paper[m]}")
            ax.legend(fontsize=7, loc="upper right")
        ax.set_yticks(range(len(seeds)), [str(s) for s in seeds], fontsize=6)
        ax.set_ylabel(f"{m}\nseed", fontsize=8)
    axs[-1, 0].set_xlabel(f"start {axis} (other coordinates of '{sc.sweep.base}')")
    _type_legend(axs[0, 0], sc)
    fig.suptitle(f"{sc.name}: type produced against the start point, per seed", fontsize=10)
    return _save(fig, path)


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
    ax3.plot(*x[0], "o", color="red")
    ax3.legend(fontsize=7)
    ax3.set_title("reproduction against the types' paths")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("nearest distance (scenario units)")
    ax.set_title("closer to one type, then the other: a switch")
    ax.legend(fontsize=7)
    fig.suptitle(f"{sc.name}: {label} changes type after the crossing (the paper's Fig. 3)", fontsize=10)
    return _save(fig, path)


def overcommit_figure(sc, rollouts: dict, n: int, mean_speed: float, path: str | Path) -> Path:
    """Velocity profiles from start ``n`` per method (hmmr thick), with ``hmmr``'s velocity
    jumps marked: steps whose jump is at least half of its largest (the paper's Fig. 5)."""
    D = sc.dim
    fig, axs = plt.subplots(1, D + 1, figsize=(4.0 * (D + 1), 3.8), layout="constrained")
    for m, roll in rollouts.items():
        lw, alpha = (2.2, 1.0) if m == "hmmr" else (1.0, 0.7)
        for d in range(D):
            axs[d].plot(roll.t, roll.xdot[n, :, d], color=method_colour(m), lw=lw, alpha=alpha, label=m)
        j = velocity_jumps(roll.xdot[n], mean_speed)
        axs[D].plot(roll.t[1:], j, color=method_colour(m), lw=lw, alpha=alpha, label=m)
    h = rollouts["hmmr"]
    j = velocity_jumps(h.xdot[n], mean_speed)
    marked = np.flatnonzero(j[5:] >= 0.5 * j[5:].max()) + 5 if j.size > 5 else np.array([], int)
    for d in range(D):
        axs[d].plot(h.t[marked + 1], h.xdot[n, marked + 1, d], "v", color="red", ms=7, label="hmmr jump")
        axs[d].set_title(f"velocity {'xyz'[d]}")
        axs[d].set_xlabel("t (s)")
    axs[D].plot(h.t[marked + 1], j[marked], "v", color="red", ms=7)
    axs[D].set_title("velocity jump per step / mean demo speed")
    axs[D].set_xlabel("t (s)")
    axs[0].legend(fontsize=7)
    fig.suptitle(f"{sc.name}, start '{sc.starts[n].name}': overcommitting (the paper's Fig. 5)", fontsize=10)
    return _save(fig, path)


def model_figure(model, rollouts: dict, path: str | Path, title: str = "") -> Path:
    """Reproductions of a saved model from one start (``reproduce --model``): positions and
    velocities over time, the path, and the HMM state centres (red)."""
    D = model.n_dim_
    fig, axes, spatial = _time_axes(D, 4.0 * D + 4.5)
    _state_centres(axes, spatial, model, model.n_steps_, model.dt_, label="state centres")
    for m, roll in rollouts.items():
        _draw(axes, spatial, roll.t, roll.x[0], roll.xdot[0], color=method_colour(m), lw=2.0, label=m)
    first = next(iter(rollouts.values()))
    spatial.plot(*first.x[0, 0], "x", color="k", ms=8, mew=2, label="start")
    spatial.legend(fontsize=8)
    if D == 2:
        spatial.set_aspect("equal", adjustable="datalim")
    axes[0][0].legend(fontsize=8)
    fig.suptitle(title or "reproductions from a saved model")
    return _save(fig, path)
