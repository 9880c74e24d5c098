"""Real-shaped recordings (issue 21): a V in a vertical plane of 3-D space whose third axis is
held exactly constant within each recording, quantised to 1 mm, in metres and in millimetres,
near and 10 m from the origin, at 20, 100 and 500 Hz (:mod:`hmmr_bullet.data.recordings`).

For every shipped method and both engines:

* bounded: every path stays inside the demonstrations' bounding box grown by
  ``BOUND_GROWTH`` times its largest side, from starts on the demonstrations and 3 cm off them;
* from a start along one type's beginning, on its arm or 3 cm off it (in the plane, out of it),
  the path ends at that type's end (methods that claim to select a type, below);
* metres and millimetres give the same paths, scaled by 1000;
* the fit report names the held axis.

Each case is fitted once per module and each (case, method, engine) rolled out once.
"""

import numpy as np
import pytest

from hmmr_bullet.core.activation import METHODS
from hmmr_bullet.core.model import TrajectoryModel
from hmmr_bullet.core.controller import BOUND_GROWTH
from hmmr_bullet.data.recordings import OFF, RecordingOptions, layout, recordings  # OFF: 3 cm

# every (case, method, engine) of this module shares the module's fits: one xdist worker runs them all
pytestmark = pytest.mark.xdist_group("real_recordings")

ENGINES = ("compiled", "numpy")
N_STATES = 10
SEED = 0
MM = 0.001  # the quantum: recordings exported at 1 mm resolution
FAR = (10.0, 10.0, 10.0)  # m: a world frame whose origin is 10 m away along every axis

# The held axis: +3 mm in every `left` recording, -3 mm in every `right` one (the two types
# recorded in two sessions, the fixture moved by a few mm): the held value then tells the types
# apart, the hardest pattern for the fit. The last two cases are the other patterns, at seeds
# whose reproductions ran away in issue 21: an N(0, 3 mm) offset per recording, and none (the
# axis constant across recordings as well).
BASE = dict(quantum=MM, offset_by_type=True, seed=SEED)
CASES = {
    "m-100Hz": RecordingOptions(**BASE),
    "mm-100Hz": RecordingOptions(**BASE, units="mm"),
    "m-100Hz-10m": RecordingOptions(**BASE, origin=FAR),
    "mm-100Hz-10m": RecordingOptions(**BASE, origin=FAR, units="mm"),
    "m-20Hz": RecordingOptions(**BASE, rate=20.0),
    "m-500Hz": RecordingOptions(**BASE, rate=500.0),
    "m-100Hz-held-y": RecordingOptions(**BASE, held_axis=1),  # the V in x-z
    "m-100Hz-random-offsets": RecordingOptions(quantum=MM, seed=4),
    "m-100Hz-no-offset": RecordingOptions(quantum=MM, held_offset=0.0, seed=2),
}
UNIT_PAIRS = (("m-100Hz", "mm-100Hz"), ("m-100Hz-10m", "mm-100Hz-10m"))

# Methods that claim to select a type: the HMM forward variable (or a max-product / branch
# rule over it) carries the type chosen at the start along the path. Not included: `gmm`
# (occupancy weights, no transitions: no notion of type or progress) and `hmmr_eq3` (the
# printed Eq. 3 read literally, documented to stall near state centres). They are still bounded.
TYPE_METHODS = tuple(m for m in METHODS if m not in ("gmm", "hmmr_eq3"))

# A path "follows its type" if it ends nearer that type's end than the other's (in the V's
# plane; the ends are 20 cm apart) having covered at least half of its way there: a path that
# took the other arm, or stalled near its start, does not. How close to the end a path comes
# is the method's accuracy, which the same recordings without the held axis (2-D) measure the
# same (issue 21's closing note); this suite is about the data's shape, not the method.
PROGRESS = 0.5

# Known failures of the methods themselves, measured the same with the held axis dropped (2-D),
# so not of the data's shape; strict: each one fails today, and a fix that makes it pass
# shows here as XPASS. At 20 Hz the starts along the right arm (1-2.5 cm up it) lie in the
# left type's first state, and the right type is only reached through the shared start state:
# the t = 0 decision of issue 22. Without a held offset, hmmr_maxproduct ends a start 3 cm
# beside the left arm 9 cm short of its end (46 % of its way; hmmr in 2-D ends a start there
# 6 cm short).
DECISION_20HZ = "issue 22: at 20 Hz the t = 0 state choice sends starts along the right arm left (2-D too)"
KNOWN = {**{("m-20Hz", m, k): DECISION_20HZ for m in TYPE_METHODS for k in ("on", "out_of_plane")},
         **{("m-20Hz", m, "in_plane"): DECISION_20HZ for m in ("hmmr", "hmmr_fwdstar")},
         ("m-100Hz-no-offset", "hmmr_maxproduct", "in_plane"): "accuracy: ends 9 cm short (hmmr without the held axis: 6 cm)"}

# the starts (VLayout.type_starts): along each type's beginning, on its arm, 3 cm off it in
# the plane (perpendicular to the arm, away from the other arm, so the type stays defined) and
# 3 cm off along the held axis; and (VLayout.around_start) the demonstrated start, on it and
# 3 cm off along each axis, where both types begin
OFFSETS = ("on", "in_plane", "out_of_plane")


def all_starts(lay) -> np.ndarray:
    """Every start of the module, those of ``type_starts`` first, in its order."""
    return np.concatenate([x for x, _ in lay.type_starts(OFF).values()] + [lay.around_start(OFF)])


@pytest.fixture(scope="module")
def case():
    """``case(name)`` -> ``(demonstrations, layout, model)``, each fitted once."""
    cache = {}

    def get(name):
        if name not in cache:
            o = CASES[name]
            d = recordings(o)
            model = TrajectoryModel(N_STATES, random_state=o.seed).fit(d.positions, d.dt, labels=d.labels)
            cache[name] = (d, layout(o), model)
        return cache[name]

    return get


@pytest.fixture(scope="module")
def paths(case):
    """``paths(name, method, engine)`` -> the rolled-out positions ``(N, T, 3)`` from
    :func:`all_starts` (default length and step: those of the recordings, as the CLI uses)."""
    cache = {}

    def get(name, method, engine):
        key = name, method, engine
        if key not in cache:
            _, lay, model = case(name)
            try:
                cache[key] = model.reproduce(all_starts(lay), method=method, engine=engine, record_h=False).x
            except Exception as e:  # a rollout that overflows is an error: the bug itself, not the test's
                cache[key] = e
        if isinstance(cache[key], Exception):
            pytest.fail(f"{name} {method} {engine}: the rollout raised {type(cache[key]).__name__}: {cache[key]}")
        return cache[key]

    return get


def split(x: np.ndarray, lay) -> dict[str, np.ndarray]:
    """The rows of ``x`` (one per start of :func:`all_starts`) per kind of ``VLayout.type_starts``."""
    out, i = {}, 0
    for kind, (s, _) in lay.type_starts(OFF).items():
        out[kind] = x[i:i + len(s)]
        i += len(s)
    return out


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("name", CASES)
def test_paths_stay_in_the_grown_box(case, paths, name, method, engine):
    d, _, _ = case(name)
    x = paths(name, method, engine)
    pos = np.vstack(d.positions)
    lo, hi = pos.min(0), pos.max(0)
    side = float((hi - lo).max())
    grow = BOUND_GROWTH * side
    beyond = np.maximum(lo - grow - x, x - hi - grow).max(axis=(1, 2))  # > 0: left the bound
    assert beyond.max() <= 1e-9 * side, (
        f"{(beyond > 1e-9 * side).sum()}/{len(x)} paths leave the demonstrations' box grown by "
        f"{BOUND_GROWTH:g} x its side ({side:.3g}), the worst by {beyond.max() / side:.3g} sides")


@pytest.mark.parametrize("kind", OFFSETS)
@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("method", TYPE_METHODS)
@pytest.mark.parametrize("name", CASES)
def test_start_along_a_type_follows_it(request, case, paths, name, method, engine, kind):
    if (name, method, kind) in KNOWN:
        request.applymarker(pytest.mark.xfail(strict=True, reason=KNOWN[name, method, kind]))
    _, lay, _ = case(name)
    x = split(paths(name, method, engine), lay)[kind]
    _, types = lay.type_starts(OFF)[kind]
    plane = list(lay.plane_axes)
    ends = lay.ends[:, plane] / lay.scale  # metres
    dist = lambda p: np.linalg.norm(p[:, None] - ends[None], axis=2)  # noqa: E731  (M, 2): to each end
    rows = np.arange(len(x))
    final, first = dist(x[:, -1, plane] / lay.scale), dist(x[:, 0, plane] / lay.scale)
    own, other, way = final[rows, types], final[rows, 1 - types], first[rows, types]
    bad = np.flatnonzero((own >= other) | (own > PROGRESS * way))
    assert not bad.size, (
        f"{bad.size}/{len(x)} starts ({kind}) do not follow their type: in-plane distances "
        f"{np.round(own[bad], 3).tolist()} m to their own end (from {np.round(way[bad], 3).tolist()} m at the "
        f"start), {np.round(other[bad], 3).tolist()} m to the other's")


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("metres, millimetres", UNIT_PAIRS)
def test_units_do_not_matter(case, paths, metres, millimetres, method, engine):
    d, _, _ = case(metres)
    side = float(np.ptp(np.vstack(d.positions), axis=0).max())
    a = paths(metres, method, engine)
    b = paths(millimetres, method, engine) / 1000.0
    assert a.shape == b.shape
    diff = np.abs(a - b).max() / side
    assert diff < 1e-9, f"metres and millimetres give paths {diff:.3g} box sides apart"


@pytest.mark.parametrize("name", CASES)
def test_fit_report_names_the_held_axis(case, name):
    _, lay, model = case(name)
    u = np.asarray(model.fit_report_.held_directions)
    assert u.shape == (1, 3) and abs(u[0, lay.held_axis]) > 1 - 1e-6  # one held direction: that axis
    assert model.fit_report_.held(["x", "y", "z"]) == ["xyz"[lay.held_axis]]
