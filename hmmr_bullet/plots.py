"""Figures in the paper's style. Uses matplotlib's non-interactive Agg backend."""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless by default: never open a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .results import atomic_write  # noqa: E402

METHOD_COLOURS = {"gmm": "tab:orange", "calinon": "tab:green", "hmmr": "tab:purple",
                  "hmmr_maxproduct": "tab:pink", "bcf": "tab:blue"}
TYPE_COLOURS = ("0.55", "tab:cyan", "tab:olive", "tab:brown")
START_STYLES = ("-", "--", ":", "-.", (0, (5, 1)), (0, (1, 1)))


def _save(fig, path: str | Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return atomic_write(path, buf.getvalue())


def reproduce_figure(result, path: str | Path) -> Path:
    """Upper row positions, lower row velocities over time (one column per dimension), and a
    spatial view: demonstrations thin, reproductions thick, HMM state centres red dots."""
    sc, demos, model = result.scenario, result.demos, result.model
    D = sc.dim
    fig = plt.figure(figsize=(4.2 * D + 5.0, 7.0), layout="constrained")
    grid = fig.add_gridspec(2, D + 1, width_ratios=[1.0] * D + [1.3])
    t_demo = np.arange(sc.n_steps) * sc.tau
    axes = [[fig.add_subplot(grid[r, d]) for d in range(D)] for r in range(2)]
    spatial = fig.add_subplot(grid[:, D], projection="3d" if D == 3 else None)
    names = "xyz"
    for x, v, lab in zip(demos.positions, demos.velocities, demos.labels):
        c = TYPE_COLOURS[lab % len(TYPE_COLOURS)]
        for d in range(D):
            axes[0][d].plot(t_demo, x[:, d], color=c, lw=0.6, alpha=0.8)
            axes[1][d].plot(t_demo, v[:, d], color=c, lw=0.6, alpha=0.8)
        spatial.plot(*x.T, color=c, lw=0.6, alpha=0.8)
    t_state = model.phase_ * (sc.n_steps - 1) * sc.tau
    for d in range(D):
        axes[0][d].plot(t_state, model.means_[:, d], "o", color="red", ms=4, zorder=5)
        axes[1][d].plot(t_state, model.means_[:, D + d], "o", color="red", ms=4, zorder=5)
    spatial.plot(*model.means_[:, :D].T, "o", color="red", ms=4, zorder=5)
    for method, roll in result.rollouts.items():
        col = METHOD_COLOURS.get(method, "k")
        for n in range(len(sc.starts)):
            ls = START_STYLES[n % len(START_STYLES)]
            label = method if n == 0 else None
            for d in range(D):
                axes[0][d].plot(roll.t, roll.x[n, :, d], color=col, lw=2.0, ls=ls, label=label)
                axes[1][d].plot(roll.t, roll.xdot[n, :, d], color=col, lw=2.0, ls=ls)
            spatial.plot(*roll.x[n].T, color=col, lw=2.0, ls=ls)
    for d in range(D):
        axes[0][d].set_title(f"position {names[d]}")
        axes[1][d].set_title(f"velocity {names[d]}")
        axes[1][d].set_xlabel("t (s)")
    axes[0][0].legend(fontsize=8, loc="best")
    starts = ", ".join(f"{s.name}: {START_STYLES[i % len(START_STYLES)]!s}" for i, s in enumerate(sc.starts)
                       if isinstance(START_STYLES[i % len(START_STYLES)], str))
    spatial.set_title(f"{sc.name}: paths (line style = start)\n{starts}", fontsize=9)
    if D == 2:
        spatial.set_aspect("equal", adjustable="datalim")
    fig.suptitle(f"{sc.name}, seed {result.seed}: demonstrations (thin), reproductions (thick), "
                 f"HMM state centres (red)")
    return _save(fig, path)


def sim_figure(sc, runs: list[dict], path: str | Path) -> Path:
    """End-effector paths against the expected ones in 3-D, and the error over time.

    ``runs``: dicts with ``label``, ``expected`` (T, 3), ``achieved`` (T, 3) and ``t`` (T,).
    """
    fig = plt.figure(figsize=(12.0, 5.5), layout="constrained")
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax = fig.add_subplot(1, 2, 2)
    cmap = plt.get_cmap("tab10")
    drawn = set()
    for i, r in enumerate(runs):
        key = r["expected"].tobytes()
        if key not in drawn:
            ax3.plot(*r["expected"].T, color="tab:blue", lw=1.0, ls="--")
            drawn.add(key)
        ax3.plot(*r["achieved"].T, color=cmap(i % 10), lw=1.8, label=r["label"])
        err = np.linalg.norm(r["achieved"] - r["expected"], axis=1) * 1000.0
        ax.plot(r["t"], err, color=cmap(i % 10), lw=1.4, label=r["label"])
    ax3.set_xlabel("x (m)")
    ax3.set_ylabel("y (m)")
    ax3.set_zlabel("z (m)")
    ax3.set_title("end effector (solid) vs expected (dashed), base frame")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("error against expected (mm)")
    ax.set_title("end-effector error over time")
    ax.legend(fontsize=7, ncol=2)
    fig.suptitle(f"{sc.name}: Baxter {sc.robot['arm']} arm in PyBullet")
    return _save(fig, path)
