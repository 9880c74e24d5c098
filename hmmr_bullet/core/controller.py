"""A rollout's controller, built once from a fitted model and the rollout's options: the
regression, the method's activation rule and the PD settings (docs/algorithm.md section 4).
The numpy loop (:mod:`.rollout`), the compiled loop (:mod:`.kernel`) and a closed-loop
:class:`~hmmr_bullet.core.policy.Policy` all run a :class:`Controller`."""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from ..errors import ModelError, shown
from .activation import RULES, ActivationRule
from .gmr import GMR, KP_MAX_DEFAULT
from .params import STABILITY_LIMIT, RolloutOptions, check_rollout_options

#: Mahalanobis radius beyond which a state's regression term saturates (:meth:`GMR.saturation`).
REGRESSION_RADIUS = 5.0
#: The path stays in the demonstrations' bounding box grown on every side by this many times
#: its largest side (:func:`bound`).
BOUND_GROWTH = 1.0


class Controller(NamedTuple):
    """The settings of one rollout's controller (:func:`make_controller`).

    Attributes
    ----------
    gmr : GMR
        The regression; positions are shifted by ``gmr.origin``.
    rule : ActivationRule
        The method's activation rule for this model.
    tau : float
        The time step (s); ``K^V = 1 / tau``.
    KP : ndarray, shape (D, D), or None
        Constant stiffness; None for the adaptive one (from the state covariances).
    current : bool
        Condition the desired position on the current velocity (Calinon 2010) rather than on
        the estimated one.
    box : (ndarray, ndarray) or None
        ``(lo, hi)``, each (D,), shifted: the box a step may not take a point farther from
        (:func:`bound`); None for a model saved without its demonstrations' bounds.
    radius : float
        The Mahalanobis radius at which each state's regression term saturates.
    """

    gmr: GMR
    rule: ActivationRule
    tau: float
    KP: np.ndarray | None
    current: bool
    box: tuple[np.ndarray, np.ndarray] | None
    radius: float = REGRESSION_RADIUS


def bound(model) -> tuple[np.ndarray, np.ndarray] | None:
    """The box ``(lo, hi)`` (each (D,)) a reproduction of ``model`` stays in: the bounding box
    of its demonstrations' positions (``model.bounds_``) grown on every side by
    :data:`BOUND_GROWTH` times its largest side; None for a model saved without it."""
    box = getattr(model, "bounds_", None)
    if box is None:
        return None
    grow = BOUND_GROWTH * float(np.ptp(box, axis=0).max())
    return box[0] - grow, box[1] + grow


def max_time_step(kp_max: float = KP_MAX_DEFAULT) -> float:
    """The largest time step (s) the controller integrates stably with stiffness up to ``kp_max``."""
    return (STABILITY_LIMIT / kp_max) ** 0.5


def _make_rule(method: str, model, o: RolloutOptions, gmr: GMR) -> ActivationRule:
    """The rule of ``method``, given every option of the rollout by name (a rule takes the
    ones it uses: an option of a new rule is a row of ``core.params`` and its field of
    :class:`RolloutOptions`, nothing here), the model's state types and the states' log
    normalisers."""
    return RULES[method](np.log(model.weights_), model.startprob_, model.transmat_, **dataclasses.asdict(o),
                         state_types=getattr(model, "state_types_", None), log_norm=gmr.log_norm)


def make_controller(model, method: str, acceleration_model=None,
                    **options) -> tuple[RolloutOptions, Controller, tuple | None]:
    """The controller of a rollout of ``model`` by ``method``: what
    :func:`~hmmr_bullet.core.rollout.rollout` and :class:`~hmmr_bullet.core.policy.Policy` share.

    Parameters
    ----------
    model : TrajectoryModel
        A fitted model.
    method : str
        A rule of :data:`~hmmr_bullet.core.activation.RULES`.
    acceleration_model : TrajectoryModel, optional
        The second HMM, on ``[xdot, xddot]`` (see :func:`~hmmr_bullet.core.rollout.rollout`).
    **options
        The rows of :data:`hmmr_bullet.core.params.ROLLOUT_PARAMS`.

    Returns
    -------
    options : RolloutOptions
        The checked options.
    controller : Controller
    acc : (GMR, ActivationRule) or None
        The second HMM's regression and rule.
    """
    if not isinstance(method, str) or method not in RULES:
        raise ModelError(f"unknown method {shown(method)} (known: {', '.join(RULES)})")
    o = check_rollout_options(**options)  # stable gains included
    gmr = model.regression(o.kp_min, o.kp_max)  # a one-line error for a model not fitted yet
    D = model.n_dim_
    acc = None
    if acceleration_model is not None:
        if getattr(acceleration_model, "n_dim_", None) != D:
            raise ModelError(f"acceleration_model: expected a fitted {D}-D model on [xdot, xddot]")
        gmr_acc = acceleration_model.regression(o.kp_min, o.kp_max)
        acc = (gmr_acc, _make_rule(method, acceleration_model, o, gmr_acc))
    box = bound(model)
    ctl = Controller(gmr, _make_rule(method, model, o, gmr), o.tau, None if o.gain == "adaptive" else np.eye(D) * o.kp,
                     o.position_given == "current_velocity",
                     None if box is None else (box[0] - gmr.origin, box[1] - gmr.origin))
    return o, ctl, acc
