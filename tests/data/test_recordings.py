"""The generator of real-shaped recordings (hmmr_bullet.data.recordings): seeded, units,
the held axis, rates, quantisation, the geometry it hands to the tests."""

import dataclasses

import numpy as np
import pytest

from hmmr_bullet import DataError
from hmmr_bullet.core.velocity import savgol_velocity
from hmmr_bullet.data.recordings import (ALONG, ARM_HEIGHT, ARM_WIDTH, COLUMNS, OFF, TYPE_NAMES,
                                         RecordingOptions, layout, recordings)

FAR = (10.0, 10.0, 10.0)


def test_same_seed_same_recordings_another_seed_others():
    a, b = recordings(RecordingOptions(seed=3)), recordings(RecordingOptions(seed=3))
    for x, y in zip(a.positions + a.velocities, b.positions + b.velocities):
        assert np.array_equal(x, y)
    c = recordings(RecordingOptions(seed=4))
    assert not any(np.array_equal(x, y) for x, y in zip(a.positions, c.positions))


def test_what_the_demonstrations_hold():
    o = RecordingOptions(per_type=3)
    d = recordings(o)
    assert d.type_names == TYPE_NAMES and d.columns == COLUMNS
    assert d.labels.tolist() == [0, 0, 0, 1, 1, 1]
    assert all(x.shape == (o.n_samples, 3) for x in d.positions)
    for x, v in zip(d.positions, d.velocities):  # what the file loader would estimate
        assert np.array_equal(v, savgol_velocity(x, d.dt))


@pytest.mark.parametrize("quantum", [0.0, 0.001])
def test_millimetres_are_the_same_recordings_scaled(quantum):
    kw = dict(quantum=quantum, origin=FAR, seed=1)
    m, mm = recordings(RecordingOptions(**kw)), recordings(RecordingOptions(**kw, units="mm"))
    for a, b in zip(m.positions, mm.positions):
        if quantum:  # each quantised in its own units: the same integer steps, to rounding
            np.testing.assert_allclose(b, 1000 * a, rtol=1e-15, atol=0)
        else:
            assert np.array_equal(b, 1000 * a)
    assert m.dt == mm.dt
    lm, lmm = layout(RecordingOptions(**kw)), layout(RecordingOptions(**kw, units="mm"))
    for f in ("starts", "ends", "along"):
        np.testing.assert_allclose(getattr(lmm, f), 1000 * getattr(lm, f), rtol=1e-15)
    assert np.array_equal(lm.outward, lmm.outward)  # a direction has no unit


@pytest.mark.parametrize("options", [
    RecordingOptions(),
    RecordingOptions(held_axis=1),
    RecordingOptions(quantum=0.001, origin=FAR, units="mm"),
    RecordingOptions(offset_by_type=True, rate=500.0),
], ids=["x", "y", "mm-quantised-far", "by-type-500Hz"])
def test_the_held_axis_is_exactly_constant_within_each_recording(options):
    d = recordings(options)
    held = options.held_axis
    values = np.array([x[0, held] for x in d.positions])
    for x in d.positions:
        assert np.all(x[:, held] == x[0, held])
        assert np.ptp(x[:, list(options.plane_axes)], axis=0).min() > 0.05 * options.scale  # the V moves
    # offset from recording to recording by a few mm around the V's start
    offsets = values / options.scale - options.origin[held]
    assert np.ptp(offsets) > 0 and np.abs(offsets).max() < 5 * options.held_offset


def test_offset_by_type_and_no_offset():
    o = RecordingOptions(offset_by_type=True, held_offset=0.004)
    d = recordings(o)
    off = np.array([x[0, 0] for x in d.positions]) - o.origin[0]
    np.testing.assert_allclose(off, np.where(d.labels == 0, 0.004, -0.004), atol=1e-15)
    d0 = recordings(RecordingOptions(held_offset=0.0))
    assert {x[0, 0] for x in d0.positions} == {0.5}  # constant across recordings as well


@pytest.mark.parametrize("rate", [20.0, 100.0, 500.0, 1000.0])
def test_the_rate_gives_the_step_and_the_length(rate):
    d = recordings(RecordingOptions(rate=rate, seconds=1.5))
    assert d.dt == 1.0 / rate
    assert {len(x) for x in d.positions} == {int(round(1.5 * rate))}


@pytest.mark.parametrize("units, origin", [("m", (0.5, 0.0, 0.3)), ("mm", (0.5, 0.0, 0.3)), ("m", FAR),
                                           ("mm", FAR)])
def test_quantisation_to_one_millimetre(units, origin):
    q = RecordingOptions(quantum=0.001, units=units, origin=origin)
    raw = recordings(dataclasses.replace(q, quantum=0.0))
    step = 0.001 * q.scale
    for a, r in zip(recordings(q).positions, raw.positions):
        k = a / step
        np.testing.assert_allclose(k, np.round(k), rtol=0, atol=1e-6)  # whole millimetres
        assert np.abs(a - r).max() <= step / 2 * (1 + 1e-9)  # the nearest one
        assert np.unique(a[:, 1]).size < np.unique(r[:, 1]).size  # and not the raw values


def test_rest_at_both_ends_near_the_layout():
    o = RecordingOptions(noise=0.0)  # noise-free: only the time jitter moves a recording
    d, lay = recordings(o), layout(o)
    n = int(round(o.rest * o.n_samples)) // 2  # well inside the rest, whatever the jitter
    for x, k in zip(d.positions, d.labels):
        plane = list(o.plane_axes)
        for part, point in ((x[:n], lay.starts[k]), (x[-n:], lay.ends[k])):
            np.testing.assert_allclose(part[:, plane], np.broadcast_to(point[plane], (n, 2)), atol=1e-12)


@pytest.mark.parametrize("held_axis", [0, 1])
def test_layout_geometry(held_axis):
    o = RecordingOptions(held_axis=held_axis, origin=(1.0, 2.0, 3.0))
    lay = layout(o)
    h, up = lay.plane_axes
    assert lay.held_axis == held_axis and up == 2 and h == 1 - held_axis
    np.testing.assert_array_equal(lay.starts, [[1.0, 2.0, 3.0]] * 2)  # a common start: the V's vertex
    for k, side in enumerate((-1, 1)):
        arm = lay.ends[k] - lay.starts[k]
        assert arm[h] == pytest.approx(side * ARM_WIDTH) and arm[up] == pytest.approx(ARM_HEIGHT)
        assert arm[held_axis] == 0
        np.testing.assert_allclose(lay.along[k], lay.starts[k] + np.outer(ALONG, arm))
        w = lay.outward[k]
        assert np.linalg.norm(w) == pytest.approx(1.0) and w[held_axis] == 0
        assert abs(w @ arm) < 1e-12  # perpendicular to the arm, in the plane
        # and away from the other arm: a start moved along it is farther from that arm's points
        other = lay.along[1 - k]
        assert np.all(np.linalg.norm(lay.along[k] + 0.03 * w - other, axis=1)
                      > np.linalg.norm(lay.along[k] - other, axis=1))


@pytest.mark.parametrize("units", ["m", "mm"])
def test_starts_on_and_off_the_arms(units):
    o = RecordingOptions(held_axis=1, units=units)
    lay = layout(o)
    d = OFF * lay.scale
    starts = lay.type_starts()
    on, types = starts["on"]
    assert on.shape == (2 * len(ALONG), 3) and types.tolist() == [0] * len(ALONG) + [1] * len(ALONG)
    np.testing.assert_array_equal(on, lay.along.reshape(-1, 3))
    x, t = starts["in_plane"]
    assert t.tolist() == types.tolist()
    np.testing.assert_allclose(np.linalg.norm(x - on, axis=1), d)
    assert np.all(x[:, 1] == on[:, 1])  # in the plane: the held axis (y) unchanged
    x, t = starts["out_of_plane"]
    assert t.tolist() == 2 * types.tolist()
    np.testing.assert_allclose(x - np.concatenate([on, on]), np.repeat([[0, d, 0], [0, -d, 0]], len(on), axis=0),
                               atol=1e-12 * lay.scale)
    around = lay.around_start()
    assert around.shape == (7, 3) and np.array_equal(around[0], lay.starts[0])
    np.testing.assert_allclose(np.abs(around[1:] - around[0]).sum(axis=1), d)  # one axis each


@pytest.mark.parametrize("field, value, words", [
    ("rate", 0.0, "rate must be a positive number of Hz"),
    ("held_axis", 2, "held_axis must be 0 or 1"),
    ("units", "cm", "units must be one of m, mm"),
    ("quantum", -0.001, "quantum must be a length >= 0"),
    ("per_type", 0, "per_type must be an integer >= 1"),
    ("rest", 0.5, "rest must be in [0, 0.5)"),
])
def test_bad_options_are_one_line_errors(field, value, words):
    with pytest.raises(DataError, match=words.replace("[", r"\[").replace("(", r"\(").replace(")", r"\)")):
        recordings(RecordingOptions(**{field: value}))
