"""Seeded recordings shaped like a real arm's: a V drawn in a vertical plane of 3-D space.

Two types, one per arm of the V (``left``, ``right``): both leave a common start at
``origin`` and end :data:`ARM_WIDTH` to the left / right along the plane's horizontal axis
and :data:`ARM_HEIGHT` up (z). Each recording rests at its start and at its end for
``rest`` of its duration and moves with a smoothstep profile in between, a little earlier
or later than its neighbours (time jitter), with iid Gaussian noise on the two in-plane
axes. The third axis (``held_axis``, horizontal) is *exactly* constant within each
recording, as a controller holding it or a planar task exported from a simulator gives,
with an offset of a few mm from one recording to the next (random, one per type, or none).
Positions may then be quantised (an encoder's or an export's resolution).

Every length in :class:`RecordingOptions` is in metres; ``units="mm"`` gives the same
recordings scaled by 1000 (the random draws do not depend on the units, the quantum, the
origin or the held axis; they depend on the seed, the rate, the duration and the counts).
:func:`layout` gives the noise-free geometry in the same units: each type's demonstrated
start and end and points along its arm's beginning, to start reproductions from.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.velocity import savgol_velocity
from ..errors import DataError
from .synthetic import Demonstrations

ARM_WIDTH = 0.10  # m: each arm's end is this far left / right of the common start
ARM_HEIGHT = 0.20  # m: and this far up
TYPE_NAMES = ("left", "right")
COLUMNS = ("x", "y", "z")
UP = 2  # z is vertical: the plane of the V is vertical whichever horizontal axis is held
UNITS = {"m": 1.0, "mm": 1000.0}
ALONG = (0.10, 0.175, 0.25)  # fractions of an arm: points along each type's beginning
TIME_JITTER = 0.02  # std of each recording's shift in time, as a share of its duration
OFF = 0.03  # m: how far off the demonstrations a robot is often placed (the starts of VLayout)


@dataclass(frozen=True)
class RecordingOptions:
    """How to generate the recordings (lengths in metres, whatever ``units``).

    Attributes
    ----------
    rate : float
        Sampling rate (Hz); the time step is ``1 / rate``.
    seconds : float
        Duration of every recording (s); it has ``round(seconds * rate)`` samples.
    per_type : int
        Recordings of each type.
    rest : float
        Share of each recording spent at rest at its start, and the same at its end.
    noise : float
        Standard deviation of the iid noise on the in-plane axes (m).
    held_axis : int
        The horizontal axis held constant within each recording (0: x, the V is in y-z;
        1: y, the V is in x-z).
    held_offset : float
        Size of the held axis' offset per recording (m).
    offset_by_type : bool
        False: each recording's offset is N(0, ``held_offset``); True: ``+held_offset`` for
        every ``left`` recording and ``-held_offset`` for every ``right`` one (the held value
        then tells the types apart).
    quantum : float
        Quantisation step (m), applied in the output units; 0: none.
    origin : tuple of float
        The common start of the V (m).
    units : {"m", "mm"}
        Units of the positions written out.
    seed : int
        Seed of every random draw.
    """

    rate: float = 100.0
    seconds: float = 1.5
    per_type: int = 4
    rest: float = 0.15
    noise: float = 0.003
    held_axis: int = 0
    held_offset: float = 0.003
    offset_by_type: bool = False
    quantum: float = 0.0
    origin: tuple[float, float, float] = (0.5, 0.0, 0.3)
    units: str = "m"
    seed: int = 0

    @property
    def scale(self) -> float:
        """Output units per metre."""
        return UNITS[self.units]

    @property
    def dt(self) -> float:
        """Time step (s)."""
        return 1.0 / self.rate

    @property
    def n_samples(self) -> int:
        """Samples per recording."""
        return int(round(self.seconds * self.rate))

    @property
    def plane_axes(self) -> tuple[int, int]:
        """The V's plane: (its horizontal axis, the vertical axis)."""
        return (1 - self.held_axis, UP)


@dataclass(frozen=True, eq=False)
class VLayout:
    """The noise-free geometry of the recordings, in their units.

    Attributes
    ----------
    starts, ends : ndarray, shape (2, 3)
        Each type's demonstrated start (the common start of the V) and end.
    along : ndarray, shape (2, len(fractions), 3)
        Points ``fractions`` of the way from each type's start to its end.
    fractions : tuple of float
    outward : ndarray, shape (2, 3)
        Unit vectors in the plane, perpendicular to each arm, pointing away from the other
        arm: a start moved along one stays nearer its own type.
    held_axis : int
    plane_axes : tuple of int
        (horizontal, vertical) axes of the V's plane.
    scale : float
        Units per metre.
    """

    starts: np.ndarray
    ends: np.ndarray
    along: np.ndarray
    fractions: tuple[float, ...]
    outward: np.ndarray
    held_axis: int
    plane_axes: tuple[int, int]
    scale: float

    def type_starts(self, off: float = OFF) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Starts along each type's beginning, where the type to follow is defined.

        Parameters
        ----------
        off : float
            How far off the arms the off-arm starts are (m).

        Returns
        -------
        dict
            ``{"on": ..., "in_plane": ..., "out_of_plane": ...}``, each ``(starts (M, 3), the
            type of each start (M,))``: the points of ``along``; the same moved ``off`` along
            ``outward`` (in the plane, away from the other arm); and moved ``off`` along the held
            axis, both ways.
        """
        d = off * self.scale
        held = np.eye(3)[self.held_axis] * d
        types = np.repeat(np.arange(len(self.along)), self.along.shape[1])
        on = self.along.reshape(-1, 3)
        return {"on": (on, types),
                "in_plane": ((self.along + d * self.outward[:, None]).reshape(-1, 3), types),
                "out_of_plane": (np.concatenate([on + held, on - held]), np.concatenate([types, types]))}

    def around_start(self, off: float = OFF) -> np.ndarray:
        """The demonstrated start and the points ``off`` (m) from it along each axis, both
        ways, ``(7, 3)``: where both types begin, so no type is expected from there."""
        s0 = self.starts[0]
        d = off * self.scale
        return np.array([s0] + [s0 + sign * d * e for e in np.eye(3) for sign in (1.0, -1.0)])


def _check(o: RecordingOptions) -> None:
    def bad(field: str, expected: str):
        raise DataError(f"recordings: {field} must be {expected}, got {getattr(o, field)!r}")

    if not (np.isfinite(o.rate) and o.rate > 0):
        bad("rate", "a positive number of Hz")
    if not (np.isfinite(o.seconds) and o.seconds > 0):
        bad("seconds", "a positive duration")
    if isinstance(o.per_type, bool) or not isinstance(o.per_type, int) or o.per_type < 1:
        bad("per_type", "an integer >= 1")
    if not 0 <= o.rest < 0.5:
        bad("rest", "in [0, 0.5)")
    for field in ("noise", "held_offset", "quantum"):
        if not (np.isfinite(getattr(o, field)) and getattr(o, field) >= 0):
            bad(field, "a length >= 0 (m)")
    if o.held_axis not in (0, 1):
        bad("held_axis", "0 or 1 (a horizontal axis; z is vertical)")
    if len(o.origin) != 3 or not np.isfinite(o.origin).all():
        bad("origin", "3 finite coordinates (m)")
    if o.units not in UNITS:
        bad("units", f"one of {', '.join(UNITS)}")
    n_rest = int(round(o.rest * o.n_samples))
    if o.n_samples - 2 * n_rest < 2:
        raise DataError(f"recordings: {o.n_samples} samples at {o.rate:g} Hz leave no motion between the rests")


def _metres(o: RecordingOptions) -> tuple[np.ndarray, np.ndarray]:
    """(starts, ends), (2, 3) each, in metres."""
    h, up = o.plane_axes
    start = np.asarray(o.origin, float)
    ends = np.repeat(start[None], 2, axis=0)
    ends[:, h] += (-ARM_WIDTH, ARM_WIDTH)
    ends[:, up] += ARM_HEIGHT
    return np.repeat(start[None], 2, axis=0), ends


def layout(options: RecordingOptions = RecordingOptions()) -> VLayout:
    """The recordings' noise-free geometry (starts, ends, points along each arm).

    Parameters
    ----------
    options : RecordingOptions

    Returns
    -------
    VLayout
        In ``options.units``.
    """
    _check(options)
    starts, ends = _metres(options)
    f = np.asarray(ALONG)
    along = starts[:, None] + f[None, :, None] * (ends - starts)[:, None]
    h, up = options.plane_axes
    outward = np.zeros((2, 3))
    for k, side in enumerate((-1.0, 1.0)):  # left arm: outward is -h and down; right: +h and down
        outward[k, h], outward[k, up] = side * ARM_HEIGHT, -ARM_WIDTH
    outward /= np.linalg.norm(outward, axis=1, keepdims=True)
    s = options.scale
    return VLayout(starts * s, ends * s, along * s, ALONG, outward, options.held_axis, options.plane_axes, s)


def recordings(options: RecordingOptions = RecordingOptions()) -> Demonstrations:
    """Generate the recordings (module docstring).

    Parameters
    ----------
    options : RecordingOptions

    Returns
    -------
    Demonstrations
        ``2 * per_type`` recordings of ``n_samples`` samples, ``left`` ones first, in
        ``options.units``; velocities by the Savitzky-Golay differentiator the file loader
        uses (:func:`hmmr_bullet.core.velocity.savgol_velocity`, default window);
        ``columns`` ``("x", "y", "z")``.
    """
    o = options
    _check(o)
    rng = np.random.default_rng(o.seed)
    T = o.n_samples
    n_rest = int(round(o.rest * T))
    u = np.linspace(0.0, 1.0, T - 2 * n_rest)
    profile = np.concatenate([np.zeros(n_rest), u * u * (3 - 2 * u), np.ones(n_rest)])
    grid = np.linspace(0.0, 1.0, T)
    starts, ends = _metres(o)
    plane = list(o.plane_axes)
    positions, labels = [], []
    for k in range(2):
        for _ in range(o.per_type):
            # the same draws, in the same order, whatever the units, quantum, origin or held axis
            shift = rng.normal(0.0, TIME_JITTER)
            noise = rng.normal(0.0, 1.0, (T, 2))
            offset = rng.normal(0.0, 1.0)
            s = np.clip(np.interp(grid - shift, grid, profile), 0.0, 1.0)
            x = starts[k][None] + s[:, None] * (ends[k] - starts[k])[None]
            x[:, plane] += o.noise * noise
            held = o.held_offset * ((1.0 if k == 0 else -1.0) if o.offset_by_type else offset)
            x[:, o.held_axis] = starts[k][o.held_axis] + held  # exactly one value per recording
            x = x * o.scale
            if o.quantum:
                q = o.quantum * o.scale
                x = np.round(x / q) * q
            positions.append(x)
            labels.append(k)
    velocities = [savgol_velocity(x, o.dt) for x in positions]
    return Demonstrations(positions, velocities, np.asarray(labels), TYPE_NAMES, o.dt, columns=COLUMNS)
