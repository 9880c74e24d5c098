"""Metrics on hand-made trajectories."""

import numpy as np
import pytest

from hmmr_bullet.core import metrics


def test_rms_and_dtw():
    t = np.linspace(0, 1, 50)
    a = np.stack([t, np.sin(3 * t)], axis=1)
    assert metrics.rms(a, a) == 0.0
    assert metrics.rms(a, a + [0.3, 0.4]) == pytest.approx(0.5)
    warped = np.stack([t**2, np.sin(3 * t**2)], axis=1)  # the same path on another timing
    assert metrics.dtw_rms(a, warped) < 0.25 * metrics.rms(a, warped)
    # the diagonal is the shortest warping path, so DTW never exceeds same-step RMS
    assert metrics.dtw_rms(a, a + [0.3, 0.4]) <= metrics.rms(a, a + [0.3, 0.4])


def test_dtw_equals_brute_force_on_tiny_sequences():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(4, 2)), rng.normal(size=(3, 2))
    best = (np.inf, 1)
    # enumerate all monotone warping paths from (0,0) to (3,2)
    def paths(i, j):
        if (i, j) == (0, 0):
            yield [(0, 0)]
            return
        for di, dj in ((1, 1), (1, 0), (0, 1)):
            if i - di >= 0 and j - dj >= 0:
                for p in paths(i - di, j - dj):
                    yield p + [(i, j)]
    for p in paths(3, 2):
        c = sum(((a[i] - b[j]) ** 2).sum() for i, j in p)
        best = min(best, (c, len(p)))
    assert metrics.dtw_rms(a, b) == pytest.approx(np.sqrt(best[0] / best[1]))


def test_type_followed_switches_and_decision_time():
    s = np.linspace(0, 1, 200)[:, None]
    left = np.hstack([-s, s])
    right = np.hstack([s, s])
    paths = [left, right]
    x = np.hstack([-s, s])[::2]  # follows left
    assert metrics.type_followed(x, paths) == 0
    assert metrics.n_switches(x, paths, margin=0.05) == 0
    sw = np.vstack([np.hstack([-s, s])[100:200:5], np.hstack([s, s])[100:200:5]])  # left then right
    assert metrics.n_switches(sw, paths, margin=0.05) == 1
    h = np.array([[0.5, 0.5], [0.8, 0.2], [0.95, 0.05]])
    types = np.eye(2)
    assert metrics.decision_time(h, types, 0.9) == 2
    assert metrics.decision_time(h[:2], types, 0.9) is None


def test_jerk_and_overcommit():
    dt = 0.01
    t = np.arange(100)[:, None] * dt
    line = np.hstack([t, 2 * t])
    assert metrics.mean_jerk(line, dt) == pytest.approx(0.0, abs=1e-6)
    assert metrics.mean_jerk(t**3, dt) == pytest.approx(6.0, rel=1e-6)
    v = np.ones((100, 2))
    v[50:] *= 3.0
    assert metrics.overcommit(v, mean_speed=np.sqrt(2)) == pytest.approx(2.0)


def _labelled(seq):
    """Points whose nearest of two vertical lines x = -1 (type 0) / x = 1 (type 1) follow ``seq``."""
    pts = {"A": [-1.0, 0.0], "B": [1.0, 0.0], "?": [0.0, 0.0]}
    return np.array([pts[c] for c in seq])


LINES = [np.array([[-1.0, y] for y in np.linspace(-1, 1, 21)]), np.array([[1.0, y] for y in np.linspace(-1, 1, 21)])]


@pytest.mark.parametrize("seq, runs", [
    ("AAAABAAAA" + "B" * 20, [0, 1]),        # a one-step flicker does not hide the A run
    ("A" * 10 + "?" * 3 + "A" * 10, [0]),    # undecided steps do not split a run
    ("A" * 20 + "BBB" + "A" * 20, [0]),      # a short excursion is not a type change
    ("A" * 10 + "B" * 10 + "A" * 10, [0, 1, 0]),
    ("???", []),
])
def test_closer_runs(seq, runs):
    assert metrics.closer_runs(_labelled(seq), LINES, margin=0.5, min_run=5) == runs
    assert metrics.n_switches(_labelled(seq), LINES, margin=0.5, min_run=5) == max(len(runs) - 1, 0)
