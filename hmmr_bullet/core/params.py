"""The tunable parameters of the estimator and of a reproduction, as one declarative table.

Each row (:class:`Param`) gives a parameter's name, kind, range, default and one-line meaning.
Everything else derives from these rows: the signature, docstring and checks of
:class:`~hmmr_bullet.core.model.TrajectoryModel` (:data:`MODEL_PARAMS`), the checks of a
rollout (:data:`ROLLOUT_PARAMS`, :func:`check_rollout_options`), the scenario's ``[model]`` and
``[reproduction]`` keys, the CLI's flags and the README's table (:func:`markdown_table`).
Size bounds are those of :mod:`hmmr_bullet.limits`; the stiffness defaults are
:mod:`hmmr_bullet.core.gmr`'s.
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass, replace
from typing import Any, Callable, Mapping, Sequence

from ..errors import DataError, HmmrError, ModelError, shown
from ..interval import Interval, as_number, pretty
from ..limits import MAX_SEED, MAX_STATES, MAX_STEPS, MAX_TIME_STEP, MIN_TIME_STEP
from .gmr import KP_DEFAULT, KP_MAX_DEFAULT, KP_MIN_DEFAULT
from .velocity import MAX_WINDOW, window_problem

KINDS = ("int", "float", "str")
MAX_INIT = 100  # EM runs of one fit (n_init)
MAX_GAIN = 1e6  # stiffness K^P (1/s^2), bounded as every number is; at 10^6 a stable step is below 1.4 ms


@dataclass(frozen=True)
class Param:
    """One parameter: its kind (``"int"``, ``"float"`` or ``"str"``, one of ``choices``), its
    range (``low``/``high`` inclusive unless ``strict_low``; None: unbounded), its default,
    whether None is a value (``none_ok``), the error class a bad value raises, and the
    symbol docs and flags show (``metavar``)."""

    name: str
    kind: str
    low: float | None = None
    high: float | None = None
    default: Any = None
    doc: str = ""
    strict_low: bool = False
    choices: tuple[str, ...] | None = None
    none_ok: bool = False
    error: type[HmmrError] = ModelError
    metavar: str | None = None
    # a rule beyond the range, on a value already in it: returns what is wrong, or None
    rule: Callable[[Any], str | None] | None = None

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"Param {self.name}: kind must be one of {KINDS}, got {self.kind!r}")
        if (self.kind == "str") != (self.choices is not None):
            raise ValueError(f"Param {self.name}: a 'str' parameter and only it takes choices")

    @property
    def interval(self) -> Interval:
        """The range of a number parameter."""
        return Interval(self.kind, self.low, self.high, self.strict_low)

    def describe(self) -> str:
        """What a valid value is, for messages: ``"an integer in [1, 500]"``,
        ``"a number in (0, 1]"``, ``"one of 'adaptive', 'constant'"``."""
        if self.kind == "str":
            what = "one of " + ", ".join(repr(c) for c in self.choices)
        else:
            what = self.interval.describe()
        return ("None or " + what) if self.none_ok else what

    def check(self, value: Any, label: str | None = None, error: type[HmmrError] | None = None) -> Any:
        """``value`` as a Python ``int``/``float``/``str`` if it is valid, else one line of
        ``error`` (default: this parameter's class) naming ``label`` (default: the name)."""
        label = self.name if label is None else label
        if value is None and self.none_ok:
            return None
        error = error or self.error
        if self.kind == "str":
            if not isinstance(value, str) or value not in self.choices:
                raise error(f"unknown {label} {shown(value)} (known: {', '.join(self.choices)})")
            return value
        out = as_number(value, self.kind)
        if out is None or not self.interval.holds(out):
            raise error(f"{label} must be {self.describe()}, got {shown(value)}")
        problem = self.rule and self.rule(out)
        if problem:
            raise error(f"{label} {shown(value)}: {problem}")
        return out

    @property
    def type_name(self) -> str:
        """The numpydoc type: ``int``, ``float``, ``{'a', 'b'}``, with ``or None``."""
        t = "{" + ", ".join(repr(c) for c in self.choices) + "}" if self.kind == "str" else self.kind
        return t + (" or None" if self.none_ok else "")

    def range_text(self) -> str:
        """The range for the README: ``[1, 500]``, ``(0, 10^6]``, ``> 0``, ``adaptive, constant``."""
        if self.kind == "str":
            text = ", ".join(f"`{c}`" for c in self.choices)
        else:
            text = self.interval.words(pretty).removeprefix("in ")
        return text + (" or None" if self.none_ok else "")


# The hyper-parameters of TrajectoryModel, in its signature's order.
MODEL_PARAMS: tuple[Param, ...] = (
    # >= 1: one state is one Gaussian (every method then reproduces the same path), and
    # pruning can leave one state anyway, so everything downstream handles K = 1
    Param("n_states", "int", 1, MAX_STATES, 10, "HMM states K before pruning (1: one Gaussian, every method alike)",
          metavar="K"),
    Param("n_iter", "int", 1, 10_000, 100, "EM iterations at most"),
    # scikit-learn GaussianMixture's n_init: where EM puts the boundaries between a type's
    # states is barely pinned down by the data, and it decides the type produced at t = 0
    # (docs/algorithm.md section 2); each run is a full fit, so the bound keeps a fit's time finite
    Param("n_init", "int", 1, MAX_INIT, 1,
          "EM runs, each from its own k-means initialisation (seeded from random_state); the best "
          "log-likelihood is kept", metavar="N"),
    Param("tol", "float", 0.0, 1e6, 1e-2, "gain in log-likelihood below which EM stops", strict_low=True),
    Param("covars_prior", "float", 0.0, 1e3, 1e-3,
          "strength lam of the covariance prior lam * I (standardised units), so no covariance collapses",
          strict_low=True),
    Param("prune_threshold", "float", 0.0, 1.0, 1e-3, "states with occupancy below prune_threshold / K are dropped"),
    Param("phase_weight", "float", 0.0, 1e3, 1.0, "weight of the phase feature in the k-means initialisation"),
    Param("velocity_window", "int", 0, MAX_WINDOW, 0,
          "Savitzky-Golay window (samples, odd, from 3) of estimated velocities; 0: about T/10; capped so fit stays linear in T",
          metavar="N", rule=window_problem),
    Param("random_state", "int", 0, MAX_SEED, None, "seed of k-means and EM; None: not reproducible", none_ok=True,
          metavar="SEED"),
)

# The options of a reproduction (core.rollout.rollout, TrajectoryModel.reproduce).
ROLLOUT_PARAMS: tuple[Param, ...] = (
    Param("n_steps", "int", 1, MAX_STEPS, None, "steps of a reproduction; None: the median demonstration length",
          none_ok=True, error=DataError, metavar="N"),
    Param("tau", "float", MIN_TIME_STEP, MAX_TIME_STEP, None, "time step (s); None: the demonstrations' dt",
          none_ok=True),
    Param("gain", "str", default="adaptive", choices=("adaptive", "constant"),
          doc="stiffness K^P: adaptive (from the state covariances, in [kp_min, kp_max]) or constant (kp)"),
    Param("kp", "float", 0.0, MAX_GAIN, KP_DEFAULT, "the constant stiffness (gain = constant)"),
    Param("kp_min", "float", 0.0, MAX_GAIN, KP_MIN_DEFAULT, "adaptive stiffness of the least certain direction"),
    Param("kp_max", "float", 0.0, MAX_GAIN, KP_MAX_DEFAULT, "adaptive stiffness of the most certain direction"),
    Param("position_given", "str", default="estimated_velocity", choices=("estimated_velocity", "current_velocity"),
          doc="the desired position is conditioned on the estimated velocity (the paper) or the current one "
              "(Calinon 2010)"),
    # gamma = 0 would be log(0): states off the branch could never win back their weight
    Param("bcf_gamma", "float", 0.0, 1.0, 0.5, "bcf: factor on the weights of the states off the branch, per step",
          strict_low=True),
    Param("bcf_threshold", "float", 0.0, 1.0, 0.01, "bcf: transitions more likely than this make the branches"),
)

#: Every parameter by name (the two tables share no name).
PARAMS: dict[str, Param] = {p.name: p for p in MODEL_PARAMS + ROLLOUT_PARAMS}


def names(params: Sequence[Param]) -> tuple[str, ...]:
    """The names of ``params``, in order."""
    return tuple(p.name for p in params)


def defaults(params: Sequence[Param]) -> dict[str, Any]:
    """``{name: default}`` of ``params``, in order."""
    return {p.name: p.default for p in params}


def check(params: Sequence[Param], values: Mapping[str, Any], where: str = "{name}", *,
          error: type[HmmrError] | None = None, what: str = "parameter") -> dict[str, Any]:
    """Check ``values`` against ``params``: every parameter, in table order, as a Python value;
    a missing one takes its default.

    Parameters
    ----------
    params : sequence of Param
        The rows to check against (:data:`MODEL_PARAMS`, :data:`ROLLOUT_PARAMS`).
    values : mapping
        Name -> value; a name not among ``params`` is an error.
    where : str
        How a message names a parameter: a format string with ``{name}``, e.g.
        ``"metadata params '{name}'"``.
    error : HmmrError subclass, optional
        The class every problem raises (default: each parameter's own).
    what : str
        What a parameter is called in the message for an unknown name.

    Returns
    -------
    dict
        Name -> checked value (``int``, ``float``, ``str`` or None).
    """
    table = {p.name: p for p in params}
    for key in values:
        if key not in table:
            raise (error or ModelError)(f"unknown {what} {shown(key)} (known: {', '.join(table)})")
    # the label is only formatted for a message: a rollout checks its options every call
    named = None if where == "{name}" else where
    return {p.name: p.check(values.get(p.name, p.default), named and named.format(name=p.name), error)
            for p in params}


@dataclass(frozen=True)
class RolloutOptions:
    """The checked options of one rollout (the rows of :data:`ROLLOUT_PARAMS`, resolved:
    ``n_steps`` and ``tau`` are numbers here)."""

    n_steps: int
    tau: float
    gain: str
    kp: float
    kp_min: float
    kp_max: float
    position_given: str
    bcf_gamma: float
    bcf_threshold: float


# a rollout runs with numbers: the None of n_steps and tau is resolved by its caller
_ROLLOUT_RESOLVED = tuple(replace(p, none_ok=False) for p in ROLLOUT_PARAMS)


#: semi-implicit Euler integrates the PD system stably only while tau^2 K^P stays below this:
#: x_{t+1} - x_hat ~ (1 - tau^2 K^P)(x_t - x_hat)
STABILITY_LIMIT = 2.0


def check_stiffness_bounds(kp_min, kp_max) -> tuple[float, float]:
    """The adaptive stiffness's bounds, checked as a rollout's (their rows, ``kp_min <=
    kp_max``): one :class:`~hmmr_bullet.errors.ModelError` line otherwise."""
    kp_min, kp_max = PARAMS["kp_min"].check(kp_min), PARAMS["kp_max"].check(kp_max)
    if kp_min > kp_max:
        raise ModelError(f"kp_min = {kp_min} exceeds kp_max = {kp_max}")
    return kp_min, kp_max


def check_rollout_options(**values: Any) -> RolloutOptions:
    """The options of a rollout, checked: :data:`ROLLOUT_PARAMS` (``n_steps`` and ``tau``
    required, the others default to the table's), ``kp_min <= kp_max`` and stable gains
    (``tau^2 K^P`` below :data:`STABILITY_LIMIT` for the largest ``K^P``).

    Raises one line of :class:`~hmmr_bullet.errors.DataError` for ``n_steps``, of
    :class:`~hmmr_bullet.errors.ModelError` for the others and for an unknown option.
    """
    v = check(_ROLLOUT_RESOLVED, values, what="rollout option")
    check_stiffness_bounds(v["kp_min"], v["kp_max"])
    tau, k_top = v["tau"], v["kp_max"] if v["gain"] == "adaptive" else v["kp"]
    if tau**2 * k_top >= STABILITY_LIMIT:
        raise ModelError(f"unstable gains: tau^2 * K^P = {tau**2 * k_top:.3g} >= {STABILITY_LIMIT:g} "
                         f"(tau = {tau}, K^P up to {k_top}); lower the gain or the time step")
    return RolloutOptions(**v)


def numpydoc(params: Sequence[Param], indent: int = 4) -> str:
    """The entries of a numpydoc ``Parameters`` section for ``params`` (type, default, range,
    meaning), indented by ``indent`` spaces; ends with a newline."""
    pad = " " * indent
    lines = []
    for p in params:
        lines.append(f"{pad}{p.name} : {p.type_name}, default={p.default!r}")
        rng = "" if p.kind == "str" else f" Range: {p.range_text()}."
        lines += textwrap.wrap(f"{p.doc[0].upper()}{p.doc[1:]}.{rng}", 96, initial_indent=pad + "    ",
                               subsequent_indent=pad + "    ", break_on_hyphens=False)
    return "\n".join(lines) + "\n"


def markdown_table() -> str:
    """The README's table of parameters (name, of the model or a reproduction, type, range,
    default, meaning), one row per parameter of :data:`MODEL_PARAMS` and :data:`ROLLOUT_PARAMS`."""
    rows = ["| parameter | of | type | range | default | meaning |", "|---|---|---|---|---|---|"]
    for where, params in (("model", MODEL_PARAMS), ("reproduction", ROLLOUT_PARAMS)):
        for p in params:
            if p.default is None:
                default = "None"
            elif p.kind == "str":
                default = f"`{p.default}`"
            else:
                default = pretty(p.default, p.kind)
            kind = "string" if p.kind == "str" else p.kind
            cells = (f"`{p.name}`", where, kind, p.range_text(), default, p.doc.replace("|", "\\|"))
            rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows) + "\n"
