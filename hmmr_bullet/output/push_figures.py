"""The figures of the perturbation section: success after a push, and one pushed run per
method. Drawn by name through :mod:`hmmr_bullet.output.figures`, like every figure."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless by default: never open a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..experiments import perturbation as pert  # noqa: E402
from ..experiments.arm_runs import workspace_map  # noqa: E402
from .figure_layout import method_bands, save_figure  # noqa: E402
from .figure_style import TYPE_COLOURS, literal_text, method_colour  # noqa: E402

_PUSH_LOOP_STYLE = {"closed": "-", "open": ":"}
#: a marker per push size in the success figure (its methods' colours stay the methods')
_SIZE_MARKERS = dict(zip(pert.PUSH_SIZES, ("o", "s", "D")))


@literal_text
def push_success_figure(scenarios: list[str], summaries: dict[str, list[dict]], displacement: dict[str, dict[str, float]],
                   methods, path: str | Path) -> Path:
    """Success after one push, as a dot plot: a column per scenario, a row per push time, in
    each panel a row per method (its colour) with a filled marker per push size (its shape)
    at the closed loop's success rate over seeds, its 95 % Wilson interval as a bar, and a
    hollow marker for each open-loop condition beside it. Each title gives how far each size
    of push moves the free arm (mm, measured)."""
    times, sizes = pert.PUSH_TIMES, list(pert.PUSH_SIZES)
    n = len(methods)
    fig, axs = plt.subplots(len(times), len(scenarios), layout="constrained", squeeze=False, sharex=True,
                            sharey=True, figsize=(3.2 * len(scenarios) + 2.4, (0.42 * n + 0.9) * len(times) + 0.6))

    def rows_of(when) -> dict:
        """The offset of each (size, loop) of one push time in its method's row, top down and
        evenly spaced: each size closed loop, then its open loop where one was run."""
        order = [(s, loop) for s in sizes for loop in ("closed", "open") if loop == "closed" or (s, when) in pert.OPEN_LOOP]
        return {key: 0.8 * ((j + 0.5) / len(order) - 0.5) for j, key in enumerate(order)}

    for c, name in enumerate(scenarios):
        mm = " / ".join(f"{1000.0 * displacement[name][s]:.0f}" for s in sizes)
        for r, when in enumerate(times):
            ax, offset = axs[r, c], rows_of(when)
            for i, m in enumerate(methods):
                for s in (s for s in summaries[name] if s["method"] == m and s["time"] == when):
                    closed = s["loop"] == "closed"
                    y = i + offset[s["size"], s["loop"]]
                    rate, (lo, hi) = s["success_rate"], s["success_ci"]
                    ax.errorbar([rate], [y], xerr=[[rate - lo], [hi - rate]], color=method_colour(m), ls="none",
                                marker=_SIZE_MARKERS[s["size"]], ms=4.5, elinewidth=0.8, capsize=1.5,
                                mfc=method_colour(m) if closed else "white")
            ax.set_xlim(-0.03, 1.03)
            ax.set_ylim(n - 0.5, -0.5)  # the first method on top
            if c == 0:  # the other columns share these rows
                ax.set_yticks(range(n), methods, fontsize=8)
            ax.grid(axis="x", color="0.9", lw=0.6)
            ax.set_title(f"{name}, push {when} the decision\n(pushes {mm} mm)", fontsize=9)
            if r == len(times) - 1:  # the rows above share its axis
                ax.set_xlabel("success rate over seeds", fontsize=8)
    handles = [plt.Line2D([], [], color="0.3", marker=_SIZE_MARKERS[s], ms=4.5, ls="none", label=f"{s} push, closed loop")
               for s in sizes]
    handles += [plt.Line2D([], [], color="0.3", marker=_SIZE_MARKERS[size], ms=4.5, ls="none", mfc="white",
                           label=f"{size} push {when} the decision, open loop") for size, when in pert.OPEN_LOOP]
    handles += [
                plt.Line2D([], [], color="0.3", lw=0.8, label="95 % Wilson interval")]
    fig.legend(handles=handles, loc="outside right center", fontsize=8, frameon=False)
    fig.suptitle("Success after one push, over seeds (right type, at rest on its goal); colour: method", fontsize=10)
    return save_figure(fig, path)


def _push_plane(sc, runs) -> tuple[int, int]:
    """The two world axes a scenario's motion is drawn on: its plane's, or (3-D) the two the
    offline paths spread most along."""
    wmap = workspace_map(sc)
    if sc.dim == 2:
        return tuple(wmap.axes)
    spread = np.ptp(np.vstack([r.offline for r in runs]), axis=0)
    a, b = sorted(np.argsort(spread)[-2:])
    return int(a), int(b)


@literal_text
def pushed_runs_figure(sc, runs: list, methods, path: str | Path) -> Path:
    """One pushed run per method (a panel each): the arm's path before, during (black) and
    after the push, closed loop and open loop, the push as an arrow where it starts, the offline
    reproduction and the types' paths behind."""
    wmap = workspace_map(sc)
    a, b = _push_plane(sc, runs)
    cols, rows_n = method_bands(len(methods))
    fig, axs = plt.subplots(rows_n, cols, figsize=(2.7 * cols + 1.8, 2.7 * rows_n + 0.5), layout="constrained",
                            squeeze=False, sharex=True, sharey=True)
    types = [wmap.to_world(t.dense(300)) for t in sc.types]
    arrow = 0.12 * sc.extent * wmap.scale  # m, drawn length of every push
    for ax, m in zip(axs.flat, methods):
        for k, t in enumerate(types):
            ax.plot(t[:, a], t[:, b], color=TYPE_COLOURS[k % len(TYPE_COLOURS)], lw=4, alpha=0.6, zorder=1)
        mine = [r for r in runs if r.method == m]
        if mine:
            ax.plot(mine[0].offline[:, a], mine[0].offline[:, b], color="0.35", ls="--", lw=0.9, zorder=2)
        for r in mine:
            first, last = r.ticks
            x = r.achieved
            style = _PUSH_LOOP_STYLE[r.condition.loop]
            ax.plot(x[:first + 1, a], x[:first + 1, b], color=method_colour(m), lw=1.0, ls=style, alpha=0.6, zorder=3)
            ax.plot(x[first:last + 2, a], x[first:last + 2, b], color="k", lw=2.0, ls=style, zorder=4)
            ax.plot(x[last + 1:, a], x[last + 1:, b], color=method_colour(m), lw=1.6, ls=style, zorder=3)
            if r.condition.loop == "closed":
                f = np.asarray(r.push.force)
                d = arrow * f / np.linalg.norm(f)
                ax.annotate("", xy=(x[first, a] + d[a], x[first, b] + d[b]), xytext=(x[first, a], x[first, b]),
                            arrowprops=dict(arrowstyle="-|>", color="k", lw=1.6), zorder=5)
        ax.set_title(m, fontsize=9)
        ax.set_aspect("equal", adjustable="box")
    for ax in axs.flat[len(methods):]:
        ax.set_visible(False)
    for ax in axs[-1]:
        ax.set_xlabel(f"{'xyz'[a]} (m)", fontsize=8)
    for ax in axs[:, 0]:
        ax.set_ylabel(f"{'xyz'[b]} (m)", fontsize=8)
    handles = [plt.Line2D([], [], color=TYPE_COLOURS[k % len(TYPE_COLOURS)], lw=4, alpha=0.6, label=f"path: {t.name}")
               for k, t in enumerate(sc.types)]
    handles += [plt.Line2D([], [], color="0.35", ls="--", lw=0.9, label="offline reproduction"),
                plt.Line2D([], [], color="0.3", lw=1.6, label="arm, closed loop"),
                plt.Line2D([], [], color="0.3", lw=1.6, ls=":", label="arm, open loop"),
                plt.Line2D([], [], color="k", lw=2.0, label="while pushed"),
                plt.Line2D([], [], color="k", lw=1.6, marker=">", label="push (direction)")]
    fig.legend(handles=handles, loc="outside right center", fontsize=8, frameon=False)
    r0 = runs[0] if runs else None
    push = "" if r0 is None else (f": {r0.condition.size} push ({np.linalg.norm(r0.push.force):.0f} N, "
                                  f"{pert.PUSH_DURATION:g} s) {r0.condition.time} the decision")
    fig.suptitle(f"{sc.name}{push}, one run per method (colour: the method)", fontsize=10)
    return save_figure(fig, path)
