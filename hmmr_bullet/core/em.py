"""EM for the trajectory model's Gaussian HMM, on hmmlearn: our initialisation, an E-step
in fewer, larger calls around hmmlearn's C forward-backward, and the fit itself
(docs/algorithm.md section 2). hmmlearn and scikit-learn load on the first fit: their import
is a large part of a command's start-up (docs/performance.md), which commands that do not
fit should not pay."""

from __future__ import annotations

import contextlib
import contextvars
import functools
import logging
import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import FitWarning, ModelError
from .features import Features, floor_covariances, widen_along
from .threads import one_blas_thread


@functools.lru_cache(maxsize=None)
def _hmm_class():
    """hmmlearn's ``GaussianHMM`` (full covariances) with its E-step done in fewer, larger
    calls, built once: the forward-backward in the "scaling" form on shifted emission
    probabilities (below), the emission density of all states in one batched product,
    the posteriors normalised with one exponential per entry (hmmlearn calls scipy's
    ``logsumexp``, whose fixed per-call cost is a large share of the EM time on sequences of
    a hundred frames), and the second-moment statistics as one matrix product (hmmlearn's
    three-operand ``einsum`` runs unoptimised). hmmlearn's C forward-backward, M-step and
    stopping rule are used as they are; the numbers agree with stock hmmlearn to rounding
    (``tests/core/test_em.py`` fits both)."""
    from hmmlearn import _hmmc
    from hmmlearn._utils import split_X_lengths
    from hmmlearn.hmm import GaussianHMM  # hmmlearn and scikit-learn: imported only to fit

    class BatchedGaussianHMM(GaussianHMM):
        _own_second_moments = False  # True while hmmlearn's statistics run without them

        def _compute_log_likelihood(self, X):
            if self.covariance_type != "full":  # pragma: no cover - we only fit full
                return super()._compute_log_likelihood(X)
            try:
                L = np.linalg.cholesky(self._covars_)
            except np.linalg.LinAlgError:  # as hmmlearn does: retry with min_covar added once
                try:
                    L = np.linalg.cholesky(self._covars_ + self.min_covar * np.eye(X.shape[1]))
                except np.linalg.LinAlgError:
                    raise ValueError("'covars' must be symmetric, positive-definite") from None
            F = X.shape[1]
            # one inverse per state (K small F x F triangles), then a batched product for all
            # samples: cheaper than K triangular solves with n right-hand sides each
            L_inv = np.linalg.inv(L)
            z = L_inv @ (X.T[None, :, :] - self.means_[:, :, None])  # (K, F, n)
            logdet = 2.0 * np.log(np.diagonal(L, axis1=1, axis2=2)).sum(1)
            return -0.5 * (F * np.log(2 * np.pi) + logdet[None, :] + np.square(z).sum(1).T)

        # Forward-backward in hmmlearn's "scaling" form (probabilities normalised per step:
        # plain products in its C code, where the "log" form takes a log-sum-exp over K x K
        # pairs per step; docs/performance.md), on emission
        # probabilities shifted per frame so that the largest is 1. The shift cancels in the
        # posteriors and the expected transitions; it is added back to the log-likelihood.
        # exp() of unshifted log-densities would underflow to 0 for a frame far from every
        # state (a log-density below -745), which the "log" form survives.
        def _shifted_frameprob(self, X):
            log_frameprob = self._compute_log_likelihood(X)
            shift = log_frameprob.max(axis=1, keepdims=True)
            return np.exp(log_frameprob - shift), float(shift.sum())

        def _fit_scaling(self, X):
            frameprob, shift = self._shifted_frameprob(X)
            log_prob, fwdlattice, scaling = _hmmc.forward_scaling(self.startprob_, self.transmat_, frameprob)
            bwdlattice = _hmmc.backward_scaling(self.startprob_, self.transmat_, frameprob, scaling)
            posteriors = self._compute_posteriors_scaling(fwdlattice, bwdlattice)
            return frameprob, log_prob + shift, posteriors, fwdlattice, bwdlattice

        def _score_scaling(self, X, lengths=None, *, compute_posteriors):
            log_prob, posteriors = 0.0, [np.empty((0, self.n_components))]
            for sub in split_X_lengths(X, lengths):
                frameprob, shift = self._shifted_frameprob(sub)
                lp, fwdlattice, scaling = _hmmc.forward_scaling(self.startprob_, self.transmat_, frameprob)
                log_prob += lp + shift
                if compute_posteriors:
                    bwdlattice = _hmmc.backward_scaling(self.startprob_, self.transmat_, frameprob, scaling)
                    posteriors.append(self._compute_posteriors_scaling(fwdlattice, bwdlattice))
            return log_prob, np.concatenate(posteriors)

        def _compute_posteriors_log(self, fwdlattice, bwdlattice):
            log_gamma = fwdlattice + bwdlattice
            if log_gamma.shape[1] == 1:  # pragma: no cover - one state: hmmlearn's own case
                return super()._compute_posteriors_log(fwdlattice, bwdlattice)
            with np.errstate(under="ignore"):
                gamma = np.exp(log_gamma - log_gamma.max(axis=1, keepdims=True))
            return gamma / gamma.sum(axis=1, keepdims=True)

        def _needs_sufficient_statistics_for_covars(self):
            return not self._own_second_moments and super()._needs_sufficient_statistics_for_covars()

        def _accumulate_sufficient_statistics(self, stats, X, lattice, posteriors, fwdlattice, bwdlattice):
            second = self.covariance_type == "full" and self._needs_sufficient_statistics_for_covars()
            self._own_second_moments = second
            try:
                super()._accumulate_sufficient_statistics(stats, X, lattice, posteriors, fwdlattice, bwdlattice)
            finally:
                self._own_second_moments = False
            if second:  # sum_t gamma_t(k) x_t x_t^T for every k, as one (K, n) @ (n, F*F) product
                n, F = X.shape
                stats["obs*obs.T"] += (posteriors.T @ (X[:, :, None] * X[:, None, :]).reshape(n, F * F)
                                       ).reshape(-1, F, F)

    return BatchedGaussianHMM


def gaussian_hmm(**kwargs):
    """Our ``GaussianHMM`` (:func:`_hmm_class`), in hmmlearn's "scaling" form unless
    ``implementation`` says otherwise."""
    return _hmm_class()(**{"implementation": "scaling", **kwargs})


@functools.lru_cache(maxsize=None)
def _quiet_monitor():
    """hmmlearn's ``ConvergenceMonitor`` (the replacement its docs describe, set as the
    model's ``monitor_``) without its log line for an iteration whose likelihood decreased:
    :attr:`~hmmr_bullet.core.model.TrajectoryModel.fit_report_` states how each EM run stopped,
    so the line would only repeat it, outside our messages. The bookkeeping is hmmlearn's."""
    from hmmlearn.base import ConvergenceMonitor

    class QuietMonitor(ConvergenceMonitor):
        def report(self, log_prob):
            self.history.append(log_prob)
            self.iter += 1

    return QuietMonitor


class _HandledLines(logging.Filter):
    """Drops hmmlearn's line on a transition row that sums to 0: :func:`run_em` expects such
    rows (a state EM emptied) and makes each a self-loop, so the line would warn of what is
    handled; and its line on more free parameters than data points, which the fit says once
    (not once per EM run) as a :class:`~hmmr_bullet.errors.FitWarning`. Its other lines pass."""

    HANDLED = ("Some rows of transmat_ have zero sum",
               # said once per fit, with what to change, by TrajectoryModel.fit (free_parameters)
               "Fitting a model with")

    def filter(self, record: logging.LogRecord) -> bool:
        return not record.getMessage().startswith(self.HANDLED)


@contextlib.contextmanager
def _without_handled_lines():
    """hmmlearn's fit logs through ``hmmlearn.base``; the filter holds only while ours runs."""
    log, quiet = logging.getLogger("hmmlearn.base"), _HandledLines()
    log.addFilter(quiet)
    try:
        yield
    finally:
        log.removeFilter(quiet)


def free_parameters(n_states: int, n_features: int) -> int:
    """The free scalars of a full-covariance Gaussian HMM, as hmmlearn counts them: the start
    probabilities, the transitions, the means and the covariances of ``n_states`` states on
    ``n_features`` features."""
    K, F = n_states, n_features
    return (K - 1) + K * (K - 1) + K * F + K * F * (F + 1) // 2


#: the list a :func:`fit_notes` block collects the fits' warnings into (None: none is open)
_NOTES: contextvars.ContextVar[list[str] | None] = contextvars.ContextVar("fit_notes", default=None)


@contextlib.contextmanager
def fit_notes():
    """``with fit_notes() as notes``: the :class:`~hmmr_bullet.errors.FitWarning` messages of
    the fits in the block are appended to ``notes`` instead of being warned. For a caller
    that reports them itself, once (a table job): per context, so per thread too, where
    ``warnings.catch_warnings`` would change the whole process's filters."""
    notes: list[str] = []
    token = _NOTES.set(notes)
    try:
        yield notes
    finally:
        _NOTES.reset(token)


def warn_if_underdetermined(n_states: int, X: np.ndarray) -> None:
    """A :class:`~hmmr_bullet.errors.FitWarning` for :meth:`TrajectoryModel.fit`'s caller when
    ``n_states`` states have more free parameters than the features ``X`` (n, F) hold numbers
    (a note of :func:`fit_notes` inside one). The covariance prior keeps such a fit finite;
    its states are still fitted to the noise."""
    free, (n, F) = free_parameters(n_states, X.shape[1]), X.shape
    if X.size >= free:
        return
    message = (f"{n_states} states have {free:,} free parameters, more than the {X.size:,} numbers of the "
               f"demonstrations ({n:,} samples of {F}): the states fit their noise; fewer states (n_states) or "
               f"more demonstrations generalise better")
    notes = _NOTES.get()
    if notes is None:
        warnings.warn(FitWarning(message), stacklevel=3)
    elif message not in notes:
        notes.append(message)


def stock_hmm(start: np.ndarray, trans: np.ndarray, means: np.ndarray, covars: np.ndarray):
    """hmmlearn's own ``GaussianHMM`` (full covariances, "log" form) with these parameters,
    for scoring and decoding."""
    from hmmlearn.hmm import GaussianHMM

    hmm = GaussianHMM(n_components=len(start), covariance_type="full", init_params="", params="")
    hmm.startprob_, hmm.transmat_, hmm.means_, hmm.covars_ = start, trans, means, covars
    hmm.n_features = means.shape[1]
    return hmm


def restart_seeds(random_state: int | None, n_init: int) -> list[int | None]:
    """The seed of each of ``n_init`` EM runs (k-means and EM): the first is ``random_state``
    itself, so one run fits exactly what a fit without restarts fits; run ``r > 0`` gets a
    seed drawn from ``SeedSequence([random_state, r])``, in ``[0, 2^32)``, the same on every
    machine. With ``random_state`` None every run is unseeded (not reproducible).

    Parameters
    ----------
    random_state : int or None
        The model's seed.
    n_init : int
        The number of runs.

    Returns
    -------
    list of int or None
        ``n_init`` seeds.
    """
    if random_state is None:
        return [None] * n_init
    return [int(random_state)] + [int(np.random.SeedSequence([int(random_state), r]).generate_state(1)[0])
                                  for r in range(1, n_init)]


def kmeans_init(Z: np.ndarray, phase: np.ndarray, lengths: np.ndarray, K: int, lam: float,
                 phase_weight: float, seed: int | None):
    """Means, covariances, start and transition probabilities from k-means label sequences."""
    from sklearn.cluster import KMeans

    pz = (phase - phase.mean()) / (phase.std() + 1e-12) * phase_weight
    km = KMeans(n_clusters=K, n_init=4, random_state=seed).fit(np.column_stack([Z, pz]))
    lab = km.labels_
    order = np.argsort([phase[lab == k].mean() if np.any(lab == k) else 2.0 for k in range(K)])
    rank = np.empty(K, int)
    rank[order] = np.arange(K)  # relabel so that states are ordered by mean phase
    lab = rank[lab]
    F = Z.shape[1]
    means = np.zeros((K, F))
    covars = np.zeros((K, F, F))
    for k in range(K):
        pts = Z[lab == k]
        means[k] = pts.mean(0) if len(pts) else Z.mean(0)
        c = np.cov(pts.T) if len(pts) > 1 else np.eye(F)
        covars[k] = c + lam * np.eye(F)
    starts = np.cumsum(lengths) - lengths
    counts = np.full((K, K), 1e-3)
    first = np.full(K, 1e-3)
    for s, n in zip(starts, lengths):
        seq = lab[s:s + n]
        first[seq[0]] += 1
        np.add.at(counts, (seq[:-1], seq[1:]), 1.0)
    return means, covars, first / first.sum(), counts / counts.sum(1, keepdims=True)


def run_em(Z: np.ndarray, lengths: np.ndarray, init: tuple, *, n_iter: int, tol: float, lam: float,
           random_state: int | None):
    """EM from ``init`` = (means, covars, start, trans) on the standardised features ``Z``
    (n, 2D): the fitted HMM and its posteriors (n, K).

    A covariance prior ``lam I`` with weight ``2D + 2``; the initial means as a prior of
    weight 1e-6. A row of the transition matrix that sums to 0 becomes a self-loop. hmmlearn's
    errors become one-line :class:`ModelError`.
    """
    means, covars, start, trans = init
    K, F = means.shape

    def em(implementation: str):
        hmm = gaussian_hmm(n_components=K, covariance_type="full", n_iter=n_iter, tol=tol,
                           random_state=random_state, init_params="", params="stmc", implementation=implementation,
                           covars_prior=np.broadcast_to(lam * np.eye(F), (K, F, F)).copy(), covars_weight=F + 2,
                           # a negligible pull to the initial means keeps a state that EM
                           # empties finite (0/0 otherwise), so it can be pruned
                           means_prior=means, means_weight=1e-6)
        hmm.monitor_ = _quiet_monitor()(hmm.monitor_.tol, hmm.monitor_.n_iter, hmm.monitor_.verbose)
        hmm.startprob_, hmm.transmat_, hmm.means_, hmm.covars_ = start.copy(), trans.copy(), means.copy(), covars.copy()
        with _without_handled_lines():
            hmm.fit(Z, lengths)
        dead = hmm.transmat_.sum(1) == 0  # never left, never visited: make it stay put
        if dead.any():
            hmm.transmat_ = np.where(dead[:, None], np.eye(K), hmm.transmat_)
        return hmm, hmm.predict_proba(Z, lengths)

    try:
        try:
            return em("scaling")
        except ValueError as e:
            # the scaled forward pass underflows when every state that explains a frame is
            # unreachable from the last one; the log form copes: the same EM, with a
            # log-sum-exp per pair of states
            if "underflow" not in str(e):
                raise
            return em("log")
    except (ValueError, np.linalg.LinAlgError) as e:
        raise ModelError(f"HMM fit failed ({str(e).splitlines()[0]}); "
                         f"try a larger covars_prior or fewer states") from None


@dataclass
class EMRun:
    """One EM run of a fit: its posteriors (n, K) and EM history (standardised units), the
    states kept, their occupancy (K,), the pruned parameters (start, transitions, means and
    covariances, standardised) and the log-likelihood per sample of that model (original units)."""

    post: np.ndarray
    history: list[float]
    keep: np.ndarray
    occupancy: np.ndarray
    pruned: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    ll: float


def pruned_parameters(hmm, keep: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The HMM's start, transitions, means and covariances restricted to the states ``keep``,
    renormalised: (K,), (K, K), (K, F), (K, F, F)."""
    idx = np.flatnonzero(keep)
    K = idx.size
    start = hmm.startprob_[idx]
    start = start / start.sum() if start.sum() > 0 else np.full(K, 1.0 / K)
    trans = hmm.transmat_[np.ix_(idx, idx)]
    rows = trans.sum(1)
    trans[rows == 0] = np.eye(K)[rows == 0]  # a state that only led to pruned ones stays put
    trans = trans / trans.sum(1, keepdims=True)
    return start, trans, hmm.means_[idx], hmm.covars_[idx]


def one_run(Z: np.ndarray, feats: Features, p: dict, seed: int | None, held: np.ndarray, held_spread: float,
             std: np.ndarray, floor_z: np.ndarray, log_jac: float) -> EMRun:
    """k-means initialisation with ``seed``, EM, the covariances widened along the held
    directions and floored, pruning, and the log-likelihood of the pruned model: one EM run
    of :meth:`TrajectoryModel.fit` (``p``: its checked hyper-parameters)."""
    K, lam, n = p["n_states"], p["covars_prior"], len(Z)
    with one_blas_thread(user_api=None), warnings.catch_warnings():
        # KMeans' memory-leak warning on some platforms is about threads we just limited.
        warnings.simplefilter("ignore", UserWarning)
        init = kmeans_init(Z, feats.phase, feats.lengths, K, lam, p["phase_weight"], seed)
        hmm, post = run_em(Z, feats.lengths, init, n_iter=p["n_iter"], tol=p["tol"], lam=lam, random_state=seed)
    # the prior lam I / (N_k + 2) alone is all a state gets along an axis its recordings
    # hold constant: micrometres, which make the activation blind to every other axis
    hmm.covars_ = floor_covariances(widen_along(hmm.covars_, held, held_spread, std), floor_z)
    occupancy = post.sum(0) / n
    keep = occupancy >= p["prune_threshold"] / K
    if not keep.any():
        raise ModelError("every state has near-zero occupancy; the data may be degenerate")
    pruned = pruned_parameters(hmm, keep)
    with one_blas_thread():
        ll = float(stock_hmm(*pruned).score(Z, feats.lengths)) / n - log_jac
    return EMRun(post, [float(h) for h in hmm.monitor_.history], keep, occupancy, pruned, ll)
