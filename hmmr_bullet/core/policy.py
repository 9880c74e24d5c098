"""The learned skill as a controller: one control tick at a time, from the measured position.

:func:`~hmmr_bullet.core.rollout.rollout` integrates the dynamical system offline from a start
point. A :class:`Policy` runs the same step (the compiled loop's, :class:`~hmmr_bullet.core.kernel.Tick`,
or the numpy loop's, :func:`~hmmr_bullet.core.rollout._step`) from wherever the arm *is*: the
position measured at each tick replaces the one the system predicted, while the rule's memory
(its last weights and, for rules that carry one, the forward variable) and the commanded
velocity carry over between calls. Fed its own output, it reproduces the rollout of the same
engine step for step.

    policy = model.policy("hmmr")
    policy.reset(x0)
    for each tick:
        x_next, xdot = policy.step(measured_position, dt)
"""

from __future__ import annotations

import copy
import math

import numpy as np

from ..errors import NOT_FITTED, DataError, ModelError, NotFittedError, shown
from ..limits import MAX_COORD
from . import kernel
from .controller import make_controller
from .params import ROLLOUT_PARAMS, STABILITY_LIMIT, names
from .rollout import _check_starts, _RuleState, _step, check_engine
from .velocity import check_time_step


class Policy:
    """A reproduction method as a step-wise controller.

    Parameters
    ----------
    model : TrajectoryModel
        A fitted model. The policy keeps it as it is now: a later refit of the model leaves
        the policy as it was (its ``model`` attribute is a copy).
    method : str
        A rule of :data:`~hmmr_bullet.core.activation.RULES`.
    acceleration_model : TrajectoryModel, optional
        The second HMM on ``[xdot, xddot]``, as in :func:`~hmmr_bullet.core.rollout.rollout`.
    engine : {"compiled", "numpy"}
        The compiled loop's tick (:class:`~hmmr_bullet.core.kernel.Tick`, for rules with
        compiled twins and no acceleration model; the others run numpy) or the numpy step.
    **options
        The options of a rollout (:data:`~hmmr_bullet.core.params.ROLLOUT_PARAMS`) but
        ``n_steps``; ``tau`` (default: the model's ``dt_``) is the step :meth:`step` takes when
        it is given no ``dt``.

    Attributes
    ----------
    h : ndarray, shape (K,), or None
        The GMR weights of the last step (None before the first).
    fallback_steps, bound_steps : int
        Steps since :meth:`reset` whose weights fell back to the ``gmm`` ones, and steps
        stopped on the demonstrations' bound (:func:`~hmmr_bullet.core.controller.bound`).
    """

    def __init__(self, model, method: str = "hmmr", *, acceleration_model=None, engine: str = "compiled",
                 **options):
        if "n_steps" in options:
            raise ModelError("a policy runs one step per call: it takes no n_steps")
        known = [n for n in names(ROLLOUT_PARAMS) if n != "n_steps"]
        unknown = next((k for k in options if k not in known), None)
        if unknown is not None:  # threads and record_h are a batch rollout's: a policy steps one start
            raise ModelError(f"unknown policy option {shown(unknown)} (known: {', '.join(known)}; and engine, "
                             f"acceleration_model)")
        if not hasattr(model, "means_"):
            raise NotFittedError(NOT_FITTED)
        check_engine(engine)
        options.setdefault("tau", model.dt_)
        # the model as it is now: a refit rebinds its attributes, and the controller below is of these
        self.model, self.method = copy.copy(model), method
        self._options, self._ctl, self._acc = make_controller(model, method, acceleration_model, n_steps=1,
                                                              **options)
        self._k_top = self._options.kp_max if self._options.gain == "adaptive" else self._options.kp
        # the compiled loop's tick for a rule with compiled twins (the numpy step for the others)
        self._compiled = engine == "compiled" and kernel.supports(self._ctl.rule, self._acc)
        self._tick = None
        self._xdot = None
        self._h = None
        self._dt_ok = None  # the last dt that passed the checks

    @property
    def h(self) -> np.ndarray | None:
        """The GMR weights of the last step, (K,) (None before the first)."""
        if self._tick is not None:
            return self._tick.h.copy() if self._tick.t else None
        return self._h

    @property
    def fallback_steps(self) -> int:
        """Steps since :meth:`reset` whose weights fell back to the ``gmm`` ones."""
        return self._count(0)

    @property
    def bound_steps(self) -> int:
        """Steps since :meth:`reset` stopped on the demonstrations' bound."""
        return self._count(1)

    def _count(self, which: int) -> int:
        """Counter ``which`` (0: fallback, 1: bound) of the engine in use, read where it lives
        (the tick's own array survives a pickle; a reference to it here would not)."""
        if self._xdot is None:
            return 0
        tick = self._tick
        counters = (self._fallback, self._stopped) if tick is None else (tick.fallback, tick.bound)
        return int(counters[which][0])

    @property
    def tau(self) -> float:
        """The default step (s)."""
        return self._options.tau

    def reset(self, x0) -> "Policy":
        """Start again, at rest at ``x0`` (D,): the rule forgets its weights and forward variable.

        Returns
        -------
        Policy
            ``self``.
        """
        x = _check_starts(self.model, x0)
        if len(x) != 1:
            raise DataError(f"reset: expected one start point ({self.model.n_dim_},), got {np.shape(x0)}")
        gmr = self._ctl.gmr
        self._xdot = np.zeros((1, self.model.n_dim_))
        self._fallback = np.zeros(1, dtype=int)
        self._fallback_acc = np.zeros(1, dtype=int)
        self._stopped = np.zeros(1, dtype=int)
        self._weights = _RuleState(self._ctl.rule, self._fallback)
        self._weights_acc = None if self._acc is None else _RuleState(self._acc[1], self._fallback_acc)
        self._origin = gmr.origin
        self._h = None
        if self._compiled:
            self._tick = kernel.Tick(self._ctl)
        return self

    def step(self, x_measured, dt: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """One control tick from the measured position.

        Parameters
        ----------
        x_measured : array_like, shape (D,)
            Where the arm is now, in the model's units.
        dt : float, optional
            Time to the next tick (s); default :attr:`tau`. It is the step of the
            semi-implicit Euler update and sets ``K^V = 1 / dt``.

        Returns
        -------
        x_next : ndarray, shape (D,)
            The position the dynamical system moves to by the next tick.
        xdot : ndarray, shape (D,)
            The velocity that gets it there.
        """
        if self._xdot is None:
            raise ModelError("call reset(x0) before step()")
        D = self.model.n_dim_
        try:
            x = np.asarray(x_measured, dtype=float)
        except (TypeError, ValueError):
            raise DataError(f"measured position: expected {D} numbers, got {x_measured!r}") from None
        if x.shape != (D,):
            raise DataError(f"measured position: expected shape ({D},), got {x.shape}")
        # per element in Python: for the few coordinates of a position, cheaper than a ufunc
        values = x.tolist()
        if not math.hypot(*values) <= MAX_COORD:  # one call passes every ordinary reading; NaN fails it
            if not all(map(math.isfinite, values)):
                raise DataError(f"measured position contains NaN or inf: {values}")
            if max(map(abs, values)) > MAX_COORD:  # bounded as reset's start is: a reading this far is no position
                raise DataError(f"measured position: coordinates up to {max(map(abs, values)):.3g}; "
                                f"at most {MAX_COORD:g}")
        tau = self.tau if dt is None else dt
        if tau != self._dt_ok or type(tau) is not type(self._dt_ok):  # checked once per value
            self._check_dt(tau)
        if self._tick is not None:
            shifted, xdot = self._tick(x - self._origin, float(tau))
            x_next, xdot = shifted + self._origin, xdot.copy()
            if not all(map(math.isfinite, x_next.tolist() + xdot.tolist())):
                raise ModelError(f"the policy diverged from {x.tolist()}: the gains are too high for this dt")
            return x_next, xdot
        gmr = self._ctl.gmr
        x1 = gmr.homogeneous(x[None])
        acc = None if self._acc is None else (self._acc[0], self._weights_acc)
        # (1, D) products run on one thread whatever the BLAS pool: no pin needed, and a pin per
        # tick would cost more than the step
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            self._xdot, h = _step(x1, self._xdot, self._weights, self._stopped, self._ctl, float(tau), acc)
        self._h = h[0]
        x_next = x1[0, :D] + self._origin
        if not np.all(np.isfinite(x_next)) or not np.all(np.isfinite(self._xdot)):
            raise ModelError(f"the policy diverged from {x.tolist()}: the gains are too high for this dt")
        return x_next, self._xdot[0].copy()

    def _check_dt(self, tau) -> None:
        """One-line errors for a step ``tau`` the system cannot take."""
        check_time_step(tau)
        if tau**2 * self._k_top >= STABILITY_LIMIT:
            raise ModelError(f"dt = {tau} is too long for K^P up to {self._k_top}: tau^2 K^P must stay below "
                             f"{STABILITY_LIMIT:g}")
        self._dt_ok = tau

    @property
    def type_(self):
        """The type the policy follows now: the one holding most of the weights ``h`` (its name
        if the model knows the names, else its index); None before the first step or for a
        model fitted without labels."""
        types = self.model.state_types_
        if self.h is None or types is None:
            return None
        k = int(np.argmax(self.h @ types))
        names = getattr(self.model, "type_names_", None)
        return names[k] if names else k
