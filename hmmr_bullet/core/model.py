"""The estimator: one Gaussian HMM on ``[position, velocity]`` fitted with hmmlearn.

:class:`TrajectoryModel` follows hmmlearn / scikit-learn: hyper-parameters in ``__init__``,
``fit`` returns ``self``, learned attributes end in ``_``. What we add around hmmlearn's EM
(docs/algorithm.md section 2):

* features are standardised before EM and the parameters mapped back afterwards, each by its
  std but by at least a share of its block's largest (positions share units, and so do
  velocities), and no state is narrower along an axis than a smaller share of it: so an axis
  a recording holds constant, or the user's choice of metres or millimetres, changes nothing
  but the units;
* our own initialisation: k-means on features plus a phase feature, states ordered by mean
  phase, transitions and start probabilities counted from the k-means label sequences
  (hmmlearn's left-right/k-means init can fail with non-PD covariances);
* a diagonal covariance prior ``lam * I`` with ``covars_weight = 2D + 2``, because
  hmmlearn's ``min_covar`` only acts at initialisation and a rarely visited state would
  otherwise collapse to a singular covariance;
* pruning of states whose occupancy is below ``prune_threshold / K``;
* ``n_init`` EM runs from as many k-means initialisations, each seeded from ``random_state``
  (:func:`~hmmr_bullet.core.em.restart_seeds`), the model of the largest log-likelihood kept,
  as scikit-learn's ``GaussianMixture`` does;
* BLAS/OpenMP threads limited to one inside the fit: on matrices this small, threads cost
  more than they share (measured: the README, Dependencies);
* an honest fit report (hmmlearn's ``monitor_.converged`` is True whenever ``n_iter`` is hit).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Sequence

import numpy as np

from .._version import __version__
from ..errors import NOT_FITTED, DataError, ModelError, NotFittedError
from .em import EMRun, one_run, restart_seeds, stock_hmm, warn_if_underdetermined
from .features import (COVAR_FLOOR, HELD_SPREAD, block_max, check_lengths, check_median_length, check_samples,
                       feature_scale, held_directions, prepare, sample_bounds)
from .gmr import GMR, KP_MAX_DEFAULT, KP_MIN_DEFAULT
from .model_file import (RECORDING_KEYS, check_saved_arrays, file_path, read_model_file, saved_metadata, saved_names,
                         saved_record, saved_recording, write_model_file)
from .params import MODEL_PARAMS, PARAMS, check, check_stiffness_bounds, names, numpydoc
from .params import defaults as _defaults
from .policy import Policy
from .rollout import Rollout, rollout
from .threads import load_fit_libraries, one_blas_thread

#: The hyper-parameters, in the signature's order (the rows of :data:`~hmmr_bullet.core.params.MODEL_PARAMS`).
HYPER_PARAMETERS = names(MODEL_PARAMS)
_DEFAULT = _defaults(MODEL_PARAMS)


@dataclass
class FitReport:
    """What EM did: iterations, log-likelihood per sample (original units), convergence."""

    n_iter: int
    max_iter: int
    converged: bool
    stopped: str  # "converged", "reached n_iter" or "likelihood decreased"
    log_likelihood: float
    history: list[float]
    n_states_fitted: int
    n_states_kept: int
    pruned: list[int]
    fit_time: float
    velocities: str  # "given", or the Savitzky-Golay windows used: "savgol(window=119)", "savgol(window=auto: 11-13)"
    # unit vectors (D,) along which the recordings barely move (HELD_RTOL): learned as held
    held_directions: list[list[float]] = field(default_factory=list)
    # the log-likelihood per sample (original units) of each EM run's model (n_init of them, in
    # the order of their seeds, em.restart_seeds; None: that run failed) and the one kept, the
    # largest. Empty in a model saved before restarts existed (one run, kept).
    restarts: list[float | None] = field(default_factory=list)
    best_restart: int = 0

    def as_dict(self) -> dict:
        """The report as a plain dict (for JSON and the saved model's metadata)."""
        return dict(self.__dict__)

    def held(self, columns: Sequence[str]) -> list[str]:
        """The held directions by name: the column of one that is an axis, else the vector."""
        out = []
        for u in np.asarray(self.held_directions, dtype=float).reshape(-1, len(columns)):
            j = int(np.abs(u).argmax())
            out.append(columns[j] if abs(u[j]) >= 0.999 else "(" + ", ".join(f"{round(v, 2) + 0.0:.2f}" for v in u) + ")")
        return out


def _rank(ll: float) -> float:
    """A run's log-likelihood for choosing the best: -inf if it is not finite."""
    return ll if np.isfinite(ll) else -np.inf


class TrajectoryModel:
    """An HMM over ``[x, xdot]`` that reproduces trajectories from a start point.

    Parameters
    ----------
    (rendered from hmmr_bullet.core.params.MODEL_PARAMS when the module loads)

    Attributes
    ----------
    means_ : ndarray, shape (K, 2D)
    covars_ : ndarray, shape (K, 2D, 2D)
    startprob_ : ndarray, shape (K,)
    transmat_ : ndarray, shape (K, K)
    weights_ : ndarray, shape (K,)
        Occupancy share of each state.
    phase_ : ndarray, shape (K,)
        Mean normalised time of each state.
    state_types_ : ndarray, shape (K, n_types), or None
        Share of each state's occupancy per type (if ``labels`` were given to ``fit``).
    fit_report_ : FitReport
    hmm_ : hmmlearn.hmm.GaussianHMM
        The pruned HMM in standardised units.
    dt_ : float
        Time step of the demonstrations (s).
    n_steps_ : int
        Median demonstration length, the default reproduction length.
    bounds_ : ndarray, shape (2, D), or None
        The demonstrations' bounding box (lowest and highest position per axis); a
        reproduction stays in it grown by its size (:func:`hmmr_bullet.core.controller.bound`).
        None in a model saved before it was recorded.

    Positions and velocities are in the user's units. :meth:`save` / :meth:`load` keep a
    fitted model in an ``.npz`` (:mod:`hmmr_bullet.core.model_file`).
    """

    def __init__(self, n_states: int = _DEFAULT["n_states"], *, n_iter: int = _DEFAULT["n_iter"],
                 n_init: int = _DEFAULT["n_init"], tol: float = _DEFAULT["tol"],
                 covars_prior: float = _DEFAULT["covars_prior"],
                 prune_threshold: float = _DEFAULT["prune_threshold"],
                 phase_weight: float = _DEFAULT["phase_weight"], velocity_window: int = _DEFAULT["velocity_window"],
                 random_state: int | None = _DEFAULT["random_state"]):
        # stored as given, checked by fit (scikit-learn's convention: clone and set_params rely on it)
        self.n_states = n_states
        self.n_iter = n_iter
        self.n_init = n_init
        self.tol = tol
        self.covars_prior = covars_prior
        self.prune_threshold = prune_threshold
        self.phase_weight = phase_weight
        self.velocity_window = velocity_window
        self.random_state = random_state

    # ------------------------------------------------------------------ parameters
    def get_params(self, deep: bool = True) -> dict:
        """The hyper-parameters as given, as in scikit-learn.

        Parameters
        ----------
        deep : bool
            scikit-learn's flag for estimators nested in others; no hyper-parameter of this
            model is an estimator, so it changes nothing.

        Returns
        -------
        dict
            Name -> value, in the signature's order.
        """
        return {key: getattr(self, key) for key in HYPER_PARAMETERS}

    def set_params(self, **params) -> "TrajectoryModel":
        """Set hyper-parameters by name, as in scikit-learn; :meth:`fit` checks the values.

        Parameters
        ----------
        **params
            Names of :data:`HYPER_PARAMETERS` and their new values; any other name is a
            :class:`ModelError` and nothing is set.

        Returns
        -------
        TrajectoryModel
            ``self``.
        """
        for key in params:
            if key not in HYPER_PARAMETERS:
                raise ModelError(f"unknown parameter {key!r} of TrajectoryModel "
                                 f"(known: {', '.join(HYPER_PARAMETERS)})")
        for key, value in params.items():
            setattr(self, key, value)
        return self

    def __repr__(self) -> str:
        """``TrajectoryModel(...)`` with the hyper-parameters that differ from the defaults."""
        changed = [f"{k}={v!r}" for k, v in self.get_params(deep=False).items() if repr(v) != repr(_DEFAULT[k])]
        return f"TrajectoryModel({', '.join(changed)})"

    # ------------------------------------------------------------------ fit
    def fit(self, X: Sequence[np.ndarray] | np.ndarray, dt: float, *, velocities=None,
            labels: Sequence[int] | None = None, lengths: Sequence[int] | None = None) -> "TrajectoryModel":
        """Fit on demonstrations.

        Parameters
        ----------
        X : list of ndarray, shape (T_n, D), or ndarray
            The demonstrations' positions: a list of arrays, a 3-D array ``(n, T, D)``, or one
            ``(sum T_n, D)`` array split by ``lengths`` (hmmlearn's style).
        dt : float
            Seconds between samples, the same in every demonstration.
        velocities : list of ndarray, shape (T_n, D), optional
            Velocities matching ``X``, used as they are. Without them they are estimated from
            the positions by a Savitzky-Golay differentiator (:func:`savgol_velocity`,
            ``velocity_window``): right for smooth recordings, but positions with noise on
            every sample (synthetic ``iid`` noise) give noise-dominated velocities, so pass
            the velocities such demonstrations come with.
        labels : sequence of int, optional
            The type of each demonstration, numbered from 0. They give ``state_types_``
            (each state's share of every type), which the mode metrics read and the
            ``hmmr_delayed`` rule commits by; without them that rule finds the types from
            the chains of the transition matrix.
        lengths : sequence of int, optional
            Samples per demonstration when ``X`` is one concatenated array. With a list or
            a 3-D array it may only repeat their lengths.

        Returns
        -------
        TrajectoryModel
            ``self``, fitted (``fit_report_`` says how EM went).

        Raises
        ------
        DataError
            One line naming the demonstration and value, for a malformed input.
        ModelError
            For a bad hyper-parameter, or a fit that failed.

        Warns
        -----
        FitWarning
            When the HMM has more free parameters than the demonstrations hold numbers.
        """
        p = check(MODEL_PARAMS, self.get_params(deep=False))
        K = p["n_states"]
        feats = prepare(X, dt, velocities, labels, lengths, p["velocity_window"])
        n = len(feats.X)
        if n < 2 * K:
            raise DataError(f"{n} samples in all for {K} states: give at least {2 * K}")
        n_steps = int(np.median(feats.lengths))  # the default reproduction length
        check_median_length(n_steps, dt)  # a model that no reproduction could run: refused before the EM
        load_fit_libraries()  # once per process: a fit's time (M4) is its EM's, not the import's
        t0 = time.perf_counter()
        mean = feats.X.mean(0)
        spread = feats.X.std(0)
        D = feats.X.shape[1] // 2
        held, motion = held_directions(feats)
        std = feature_scale(spread, D, held)
        Z = (feats.X - mean) / std
        log_jac = float(np.log(std).sum())  # per sample, for the likelihood in original units
        floor_z = (COVAR_FLOOR * block_max(spread, D) / std) ** 2
        lls: list[float | None] = []  # per run; only the best run's arrays are kept
        run, best, failure = None, 0, None
        for r, seed in enumerate(restart_seeds(p["random_state"], p["n_init"])):
            try:
                this = one_run(Z, feats, p, seed, held, HELD_SPREAD * motion, std, floor_z, log_jac)
            except ModelError as e:  # this initialisation failed; another may not
                lls.append(None)
                failure = failure or e
                continue
            lls.append(this.ll)
            # the largest log-likelihood, the first of equals; a non-finite one ranks last
            if run is None or _rank(this.ll) > _rank(run.ll):
                run, best = this, r
        if run is None:
            raise failure
        self._set_params(run, feats, mean, std)
        self.dt_ = float(dt)
        self.n_steps_ = n_steps
        self.bounds_ = np.vstack([feats.X[:, :D].min(0), feats.X[:, :D].max(0)])  # the rollout's bound grows it
        hist = run.history
        # hmmlearn stops when the gain is below tol, a drop included; a drop larger than tol
        # is not convergence, and hitting n_iter is not either
        delta = hist[-1] - hist[-2] if len(hist) >= 2 else np.inf
        converged = bool(abs(delta) < p["tol"])
        stopped = ("converged" if converged else "likelihood decreased" if delta < 0
                   else "reached n_iter")
        self.fit_report_ = FitReport(
            n_iter=len(hist), max_iter=p["n_iter"], converged=converged, stopped=stopped, log_likelihood=run.ll,
            history=[h / n - log_jac for h in hist], n_states_fitted=K, n_states_kept=int(run.keep.sum()),
            pruned=[int(i) for i in np.flatnonzero(~run.keep)], fit_time=time.perf_counter() - t0,
            velocities=feats.velocities, held_directions=held.T.tolist(),
            restarts=lls, best_restart=best)
        self._fitted_params = p  # what save records: set_params after the fit does not change the fit
        warn_if_underdetermined(K, feats.X)  # once the fit is done: a fit refused says its error alone
        return self

    def _set_params(self, run: EMRun, feats, mean, std) -> None:
        idx = np.flatnonzero(run.keep)
        self._set_hmm(*run.pruned, mean, std)
        w = run.occupancy[idx]
        self.weights_ = w / w.sum()
        p = run.post[:, idx]
        self.phase_ = (p * feats.phase[:, None]).sum(0) / p.sum(0)
        self.state_types_ = None
        self.columns_ = self.type_names_ = None  # names of the coordinates and types, if the caller knows them
        # the arm, frame and units of the recordings, if they came from one (RECORDING_KEYS)
        for key in RECORDING_KEYS:
            setattr(self, f"{key}_", None)
        if feats.labels is not None:
            onehot = np.eye(feats.labels.max() + 1)[feats.labels]
            st = p.T @ onehot
            self.state_types_ = st / st.sum(1, keepdims=True)
        self.n_dim_ = feats.X.shape[1] // 2

    def _set_hmm(self, start: np.ndarray, trans: np.ndarray, means_z: np.ndarray, covars_z: np.ndarray,
                 mean: np.ndarray, std: np.ndarray, advice: str = "raise covars_prior or reduce n_states") -> None:
        """``means_``/``covars_`` (user units), ``startprob_``, ``transmat_``, ``hmm_`` and the
        scaler from the standardised parameters: (K,), (K, K), (K, 2D), (K, 2D, 2D), (2D,), (2D,).
        Shared by :meth:`fit` and :meth:`load`, so a loaded model computes the same bits."""
        self.means_ = means_z * std + mean
        self.covars_ = covars_z * np.outer(std, std)
        for k, c in enumerate(self.covars_):
            ev = np.linalg.eigvalsh(c)
            if not np.all(np.isfinite(ev)) or ev[0] <= 0:
                raise ModelError(f"state {k}: degenerate covariance (smallest eigenvalue {ev[0]:.3g}); {advice}")
        self.startprob_, self.transmat_ = start, trans
        self._hmm_params = (start, trans, means_z, covars_z)  # hmm_ is built from them on first use
        self.__dict__.pop("_hmm", None)
        self._scaler = (mean, std)
        self._regression: tuple | None = None  # GMR matrices, built on first use (regression())

    @property
    def hmm_(self):
        """The fitted (pruned) hmmlearn ``GaussianHMM`` in standardised units, for
        :meth:`score` and :meth:`predict`. Built on first use: a loaded or unpickled model
        reproduces without importing hmmlearn and scikit-learn, which are slow to import."""
        if "_hmm" not in self.__dict__:
            if "_hmm_params" not in self.__dict__:
                raise NotFittedError(NOT_FITTED)
            self._hmm = stock_hmm(*self._hmm_params)
        return self._hmm

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state.pop("_hmm", None)  # rebuilt from _hmm_params where it is used
        return state

    # ------------------------------------------------------------------ use
    def _check_fitted(self) -> None:
        if not hasattr(self, "means_"):
            raise NotFittedError(NOT_FITTED)

    def __sklearn_is_fitted__(self) -> bool:
        """For scikit-learn's ``check_is_fitted``."""
        return hasattr(self, "means_")

    def __sklearn_tags__(self):
        """For scikit-learn's utilities (``get_tags``, ``check_is_fitted``; scikit-learn >= 1.6):
        an estimator of 2-D arrays, no target. Imported here: only those utilities ask."""
        from sklearn.utils import Tags, TargetTags

        return Tags(estimator_type=None, target_tags=TargetTags(required=False))

    def _features(self, X, lengths) -> tuple[np.ndarray, np.ndarray | None]:
        """``[x, xdot]`` samples checked for :meth:`score` and :meth:`predict`, standardised,
        and ``lengths`` checked (whole numbers, positive, summing to n_samples)."""
        self._check_fitted()
        what = "X ([x, xdot] samples)"
        x = check_samples(X, 2 * self.n_dim_, what, bound=sample_bounds(self.n_dim_))
        if lengths is not None:
            lengths = check_lengths(lengths, what, len(x))
        mean, std = self._scaler
        return (x - mean) / std, lengths

    def score(self, X: np.ndarray, lengths: Sequence[int] | None = None) -> float:
        """Log-likelihood of ``[x, xdot]`` samples (original units).

        Parameters
        ----------
        X : ndarray, shape (n_samples, 2 n_dim)
            Positions and velocities side by side, as :attr:`means_` holds them.
        lengths : sequence of int, optional
            Samples per sequence, if ``X`` holds several (summing to ``n_samples``).

        Returns
        -------
        float
        """
        z, lengths = self._features(X, lengths)
        with one_blas_thread():
            return float(self.hmm_.score(z, lengths)) - len(z) * np.log(self._scaler[1]).sum()

    def predict(self, X: np.ndarray, lengths: Sequence[int] | None = None) -> np.ndarray:
        """Most likely state sequence (Viterbi) of ``[x, xdot]`` samples.

        Parameters
        ----------
        X : ndarray, shape (n_samples, 2 n_dim)
            Positions and velocities side by side.
        lengths : sequence of int, optional
            Samples per sequence, if ``X`` holds several.

        Returns
        -------
        ndarray of int, shape (n_samples,)
        """
        z, lengths = self._features(X, lengths)
        with one_blas_thread():
            return self.hmm_.predict(z, lengths)

    @property
    def n_states_(self) -> int:
        """Number of states kept after pruning."""
        self._check_fitted()
        return len(self.weights_)

    def state_distance(self, X: np.ndarray) -> np.ndarray:
        """How far each position is from the states: the Mahalanobis distance to the nearest
        state's position Gaussian (beyond :data:`~hmmr_bullet.core.controller.REGRESSION_RADIUS`
        the regression extrapolates).

        Parameters
        ----------
        X : ndarray of shape (n_samples, n_dim) or (n_dim,)
            Positions, in the demonstrations' units.

        Returns
        -------
        ndarray of shape (n_samples,)
        """
        self._check_fitted()
        D = self.n_dim_
        X = check_samples(X, D, "positions", one_ok=True)
        diff = X[None, :, :] - self.means_[:, None, :D]  # (K, n, D)
        z = np.linalg.solve(np.linalg.cholesky(self.covars_[:, :D, :D])[:, None], diff[..., None])[..., 0]
        return np.sqrt(np.min(np.sum(z * z, axis=-1), axis=0))

    def regression(self, kp_min: float = KP_MIN_DEFAULT, kp_max: float = KP_MAX_DEFAULT) -> GMR:
        """The regression matrices of the fitted states for these stiffness bounds
        (:class:`~hmmr_bullet.core.gmr.GMR`), built once and cached."""
        self._check_fitted()
        key = check_stiffness_bounds(kp_min, kp_max)
        if self._regression is None or self._regression[0] != key:
            self._regression = (key, GMR.from_params(self.means_, self.covars_, kp_min, kp_max))
        return self._regression[1]

    def reproduce(self, start: np.ndarray, method: str = "hmmr", n_steps: int | None = None, *,
                  tau: float | None = None, **options) -> Rollout:
        """Reproduce from start point(s).

        Parameters
        ----------
        start : array_like, shape (D,) or (N, D)
            Start point(s), in the demonstrations' units.
        method : str
            An activation rule of :data:`hmmr_bullet.core.activation.RULES`.
        n_steps : int, optional
            Number of steps (default: the median demonstration length).
        tau : float, optional
            Time step in seconds (default: the demonstrations' ``dt``).
        **options
            Passed to :func:`hmmr_bullet.core.rollout.rollout` (gains, ``position_given``,
            ``bcf_gamma``, ``acceleration_model``, ``record_h``).

        Returns
        -------
        Rollout
        """
        self._check_fitted()
        return rollout(self, start, method=method, n_steps=self.n_steps_ if n_steps is None else n_steps,
                       tau=self.dt_ if tau is None else tau, **options)

    def policy(self, method: str = "hmmr", **options) -> Policy:
        """The reproduction as a step-wise controller (:class:`~hmmr_bullet.core.policy.Policy`):
        ``reset(x0)``, then ``step(x_measured, dt)`` once per control tick.

        Parameters
        ----------
        method : str
            An activation rule of :data:`hmmr_bullet.core.activation.RULES`.
        **options
            As for :meth:`reproduce` (``tau`` defaults to the demonstrations' ``dt``), but
            ``n_steps``.

        Returns
        -------
        Policy
        """
        return Policy(self, method, **options)

    # ------------------------------------------------------------------ persistence
    def _fitted_with(self) -> dict:
        """The hyper-parameters the model was fitted with (its own for a model pickled before
        they were kept)."""
        return dict(getattr(self, "_fitted_params", None) or {k: getattr(self, k) for k in HYPER_PARAMETERS})

    def save(self, path: str | Path) -> Path:
        """Write the fitted model to ``path`` (an ``.npz``, atomically; no suffix is added).

        Arrays: ``means_``, ``covars_``, ``startprob_``, ``transmat_``, ``weights_``, ``phase_``,
        ``state_types_`` (if fitted with labels), ``bounds_`` (the demonstrations' box), ``hmm_means``/``hmm_covars`` (the same
        parameters in standardised units, which ``predict``/``score`` use), ``scaler_mean``/
        ``scaler_std`` (2D,); ``metadata``: a JSON string (format, version, hyper-parameters,
        ``dt``, ``n_steps``, ``n_dim``, ``fit_report``, package version).
        """
        self._check_fitted()
        path = file_path(path, "save")
        mean, std = self._scaler
        arrays = {"means_": self.means_, "covars_": self.covars_, "startprob_": self.startprob_,
                  "transmat_": self.transmat_, "weights_": self.weights_, "phase_": self.phase_,
                  "hmm_means": self._hmm_params[2], "hmm_covars": self._hmm_params[3],
                  "scaler_mean": mean, "scaler_std": std}
        if self.state_types_ is not None:
            arrays["state_types_"] = self.state_types_
        if getattr(self, "bounds_", None) is not None:
            arrays["bounds_"] = self.bounds_
        meta = {"package_version": __version__,
                "params": self._fitted_with(), "dt": self.dt_,
                "n_steps": self.n_steps_, "n_dim": self.n_dim_, "fit_report": self.fit_report_.as_dict()}
        for key in ("columns", "type_names"):  # optional names, for readers of the results
            value = getattr(self, f"{key}_", None)
            if value is not None:
                meta[key] = list(value)
        for key in RECORDING_KEYS:  # where the recordings came from: a sim of the model uses the same arm
            value = getattr(self, f"{key}_", None)
            if value is not None:
                meta[key] = str(value)
        try:  # a file that load would refuse is not written (an attribute set by hand, e.g. type_names_)
            type(self)._from_saved(arrays, saved_metadata(meta))
        except ModelError as e:
            raise ModelError(f"{path}: not saved, it would not load: {e}") from None
        return write_model_file(path, arrays, meta)

    @classmethod
    def load(cls, path: str | Path) -> TrajectoryModel:
        """Read a model written by :meth:`save`; it predicts and reproduces bit for bit as the
        saved one. Every problem with the file is one :class:`ModelError` line naming it."""
        path = file_path(path, "load")
        arrays, meta = read_model_file(path)
        try:
            return cls._from_saved(arrays, meta)
        except ModelError as e:
            raise ModelError(f"{path}: {e}") from None

    @classmethod
    def _from_saved(cls, a: dict[str, np.ndarray], meta: dict) -> TrajectoryModel:
        params = meta.get("params")
        if isinstance(params, dict) and "n_init" not in params:  # written before restarts: one EM run
            params = {**params, "n_init": 1}
        if not isinstance(params, dict) or set(params) != set(HYPER_PARAMETERS):
            raise ModelError(f"metadata 'params' must hold {', '.join(HYPER_PARAMETERS)}")
        # a file is not trusted: its hyper-parameters are checked against the same table as fit's
        params = check(MODEL_PARAMS, params, "metadata params '{name}'", error=ModelError)
        report = saved_record(meta, "fit_report", FitReport)
        D = meta.get("n_dim")
        if isinstance(D, bool) or not isinstance(D, int) or D < 1:
            raise ModelError(f"metadata 'n_dim' must be an integer >= 1, got {D!r}")
        check_saved_arrays(a, D)
        a = {k: np.asarray(v, dtype=np.float64) for k, v in a.items()}
        # the steps a reproduction takes by default: the rollout's own options, set
        dt, n_steps = (replace(PARAMS[name], none_ok=False).check(meta.get(key), f"metadata '{key}'", ModelError)
                       for name, key in (("tau", "dt"), ("n_steps", "n_steps")))
        model = cls(**params)
        model._set_hmm(a["startprob_"], a["transmat_"], a["hmm_means"], a["hmm_covars"],
                       a["scaler_mean"], a["scaler_std"], advice="the file is damaged")
        # the user-unit copies are for readers of the file; they must be what the
        # standardised parameters give, or the file was edited inconsistently
        for key, rebuilt in (("means_", model.means_), ("covars_", model.covars_)):
            if not np.allclose(a[key], rebuilt, rtol=1e-9, atol=1e-12):
                raise ModelError(f"{key} do not match hmm_{key[:-1]} and the scaler")
        model.weights_, model.phase_ = a["weights_"], a["phase_"]
        model.state_types_ = a.get("state_types_")
        model.bounds_ = a.get("bounds_")  # None in files written before the bound: no bound
        model.n_dim_, model.dt_, model.n_steps_ = D, float(dt), n_steps
        model.fit_report_ = report
        model._fitted_params = params
        n_types = model.state_types_.shape[1] if model.state_types_ is not None else None
        for key, value in {**saved_names(meta, D, n_types), **saved_recording(meta)}.items():
            setattr(model, f"{key}_", value)
        return model


def _render_parameters(doc: str) -> str:
    """``doc`` with its placeholder line replaced by the table's entries, at the placeholder's
    indentation (Python 3.13 strips docstrings' indentation when it compiles them)."""
    placeholder = "(rendered from hmmr_bullet.core.params.MODEL_PARAMS when the module loads)\n"
    at = doc.index(placeholder)
    line = doc.rfind("\n", 0, at) + 1
    return doc[:line] + numpydoc(MODEL_PARAMS, indent=at - line) + doc[at + len(placeholder):]


if TrajectoryModel.__doc__:  # None under python -OO
    TrajectoryModel.__doc__ = _render_parameters(TrajectoryModel.__doc__)
