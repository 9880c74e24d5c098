"""Decision accuracy: does the start point alone pick the type, on every training draw?

Along a scenario's ``[sweep]`` line with a ``boundary`` (the paper's V: x < 2 goes left,
x > 2 right), the starts at most ``margin`` below it should give ``low_type`` and those at
least ``margin`` above it ``high_type``; decision accuracy is the share that do, counted over
the starts within ``window``. Per seed it comes with the difference of the first states'
expected durations, the quantity that sets where ``hmmr``'s t = 0 choice changes sides
(docs/algorithm.md section 3, *The type is chosen at t = 0*; section 5, decision accuracy).
"""

from __future__ import annotations

import numpy as np

from ..core.model import TrajectoryModel
from ..scenario import Scenario
from .stats import median_iqr, wilson

def first_state_gap(model: TrajectoryModel, low: int, high: int) -> float | None:
    """``n_high - n_low``: how many frames longer the state the high type starts in lasts
    than the low type's, each the expected duration ``1 / (1 - a_ii)`` of the state ``i``
    maximising ``pi_i s_ik`` (``s_ik``: state i's share of type k, ``state_types_``).

    Parameters
    ----------
    model : TrajectoryModel
        A model fitted with labels.
    low, high : int
        The types' indices.

    Returns
    -------
    float or None
        The difference in frames (None: the model has no state types, or a first state
        never leaves itself).
    """
    st = model.state_types_
    if st is None:
        return None
    pi, A = model.startprob_, model.transmat_
    stay = [A[i, i] for i in (int(np.argmax(pi * st[:, k])) for k in (low, high))]
    if max(stay) >= 1.0:
        return None
    return float(1.0 / (1.0 - stay[1]) - 1.0 / (1.0 - stay[0]))


def decision_row(sc: Scenario, method: str, values: np.ndarray, types: np.ndarray,
                 model: TrajectoryModel) -> dict:
    """One method's decision along the line for one fit (the table's ``decision.csv`` row
    without scenario and seed: :data:`~hmmr_bullet.experiments.columns.DECISION_COLUMNS`).

    Parameters
    ----------
    sc : Scenario
        A scenario whose ``[sweep]`` has a boundary.
    method : str
    values : ndarray, shape (G,)
        The swept coordinate of every start of the line.
    types : ndarray, shape (G,)
        The type index produced from each start.
    model : TrajectoryModel
        The fit the types came from.

    Returns
    -------
    dict
        ``low_correct``/``low_starts`` and ``high_correct``/``high_starts`` (counted starts
        that gave the expected type, and how many were counted), ``accuracy`` (their pooled
        share), ``splits`` (more than one type among the counted window's starts) and
        ``gap_frames`` (:func:`first_state_gap`).
    """
    sw = sc.sweep
    lo_k, hi_k = sc.type_index(sw.low_type), sc.type_index(sw.high_type)
    window, low, high = sw.sides(values)
    lc, hc = int((types[low] == lo_k).sum()), int((types[high] == hi_k).sum())
    n = int(low.sum() + high.sum())
    return {"method": method, "low_correct": lc, "low_starts": int(low.sum()), "high_correct": hc,
            "high_starts": int(high.sum()), "accuracy": (lc + hc) / n,
            "splits": bool(np.unique(types[window]).size > 1), "gap_frames": first_state_gap(model, lo_k, hi_k)}


def line_fit(x, y) -> tuple[float | None, float | None, float | None]:
    """Least-squares line ``y = intercept + slope x`` and Pearson's r (None, None, None with
    fewer than 3 points or no spread in either)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if x.size < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return None, None, None
    slope, intercept = np.polyfit(x, y, 1)
    return float(slope), float(intercept), float(np.corrcoef(x, y)[0, 1])


def summarise_decision(decision_rows: list[dict], sweep_rows: list[dict], scenario: str, methods) -> list[dict]:
    """Per method of one scenario: decision accuracy over the seeds with its 95 % Wilson
    interval, the seeds that never split the window, the switch point's median and
    quartiles over the seeds whose line changes type, and the switch point against the
    first states' duration gap (slope, intercept, r).

    The interval counts the seeds as the units (n = seeds, the pooled share as the rate):
    the starts of one seed share its fit, so they are not independent draws, and an interval
    over starts would be too narrow.

    Parameters
    ----------
    decision_rows : list of dict
        :data:`~hmmr_bullet.experiments.columns.DECISION_COLUMNS` rows.
    sweep_rows : list of dict
        :data:`~hmmr_bullet.experiments.columns.TABLE_SWEEP_COLUMNS` rows of the same seeds.
    scenario : str
    methods : sequence of str

    Returns
    -------
    list of dict
        :data:`~hmmr_bullet.experiments.columns.DECISION_SUMMARY_COLUMNS` rows, plus
        ``per_seed``: (seed, gap_frames, switch_at) for the figure.
    """
    out = []
    for m in methods:
        rows = sorted((r for r in decision_rows if r["scenario"] == scenario and r["method"] == m),
                      key=lambda r: r["seed"])
        if not rows:
            continue
        switch = {r["seed"]: r["switch_at"] for r in sweep_rows if r["scenario"] == scenario and r["method"] == m}
        correct = sum(r["low_correct"] + r["high_correct"] for r in rows)
        counted = sum(r["low_starts"] + r["high_starts"] for r in rows)
        n, share = len(rows), correct / counted
        lo, hi = wilson(share * n, n)
        found = [switch[r["seed"]] for r in rows if switch.get(r["seed"]) is not None]
        med, q25, q75 = median_iqr(found)
        pairs = [(r["gap_frames"], switch[r["seed"]]) for r in rows
                 if r["gap_frames"] is not None and switch.get(r["seed"]) is not None]
        slope, intercept, r = line_fit(*zip(*pairs)) if pairs else (None, None, None)
        out.append({"scenario": scenario, "method": m, "n_seeds": n, "correct": correct, "counted": counted,
                    "accuracy": share, "ci_low": lo, "ci_high": hi,
                    "never_split": " ".join(str(r["seed"]) for r in rows if not r["splits"]),
                    "switch_median": med, "switch_q25": q25, "switch_q75": q75, "switch_found": len(found),
                    "slope": slope, "intercept": intercept, "r": r,
                    "per_seed": [(r["seed"], r["gap_frames"], switch.get(r["seed"])) for r in rows]})
    return out
