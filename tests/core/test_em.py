"""EM (hmmr_bullet.core.em): our E-step around hmmlearn's C code against stock hmmlearn."""

import logging

import numpy as np
import pytest
from hmmlearn.hmm import GaussianHMM
from hmmlearn.stats import log_multivariate_normal_density

from hmmr_bullet.core import em
from hmmr_bullet.core.em import gaussian_hmm
from hmmr_bullet.experiments.reproduce import build_model


def _stock(**kwargs):
    """hmmlearn's own GaussianHMM in its default "log" form, whatever the fit asks for."""
    return GaussianHMM(**{**kwargs, "implementation": "log"})


def _fit(sc, demos):
    return build_model(sc, sc.seed).fit(demos.positions, dt=demos.dt, velocities=demos.velocities,
                                        labels=demos.labels)


def test_batched_emission_density_equals_hmmlearn():
    rng = np.random.default_rng(0)
    K, F = 4, 6
    a = rng.normal(size=(K, F, F))
    hmm = gaussian_hmm(n_components=K, covariance_type="full")
    hmm.means_ = rng.normal(size=(K, F))
    hmm.n_features = F
    hmm.covars_ = a @ a.transpose(0, 2, 1) + 0.5 * np.eye(F)
    X = rng.normal(size=(30, F))
    want = log_multivariate_normal_density(X, hmm.means_, hmm.covars_, "full")
    np.testing.assert_allclose(hmm._compute_log_likelihood(X), want, rtol=1e-10)


def test_scaled_forward_backward_survives_frames_far_from_every_state():
    """The "scaling" forward-backward on per-frame shifted emission probabilities: where a
    frame's log-densities are all below -745 (exp() underflows to 0), the log-likelihood and
    the posteriors still equal hmmlearn's "log" implementation."""
    rng = np.random.default_rng(1)
    K, F = 3, 2
    params = dict(startprob_=np.array([0.6, 0.3, 0.1]), transmat_=np.array([[0.8, 0.2, 0.0], [0.1, 0.8, 0.1],
                                                                              [0.0, 0.3, 0.7]]),
                  means_=np.array([[0.0, 0.0], [3.0, 0.0], [6.0, 1.0]]), covars_=np.tile(0.1 * np.eye(F), (K, 1, 1)))
    ours = gaussian_hmm(n_components=K, covariance_type="full")
    stock = GaussianHMM(n_components=K, covariance_type="full", implementation="log")
    for hmm in (ours, stock):
        hmm.n_features = F
        for k, v in params.items():
            setattr(hmm, k, v)
    X = rng.normal(size=(40, F)) + np.linspace(0, 6, 40)[:, None] * np.array([1.0, 0.1])
    X[17] = [60.0, -40.0]  # log-density ~ -2e4 under every state
    assert ours.implementation == "scaling"
    assert ours._compute_log_likelihood(X[17:18]).max() < -745
    lengths = [25, 15]
    np.testing.assert_allclose(ours.score(X, lengths), stock.score(X, lengths), rtol=1e-12)
    np.testing.assert_allclose(ours.predict_proba(X, lengths), stock.predict_proba(X, lengths), atol=1e-12)
    assert np.isfinite(ours.score(X))


def test_a_scaled_pass_that_underflows_falls_back_to_the_log_form(fitted, monkeypatch):
    """hmmlearn's scaled forward pass raises on underflow (every state that explains a frame
    unreachable); the fit then runs the log form from the same start: stock hmmlearn's model."""
    sc, demos, _ = fitted("v_shape")
    ours = em.gaussian_hmm
    tried = []

    def underflowing(**kwargs):
        hmm = ours(**kwargs)
        tried.append(hmm.implementation)
        if hmm.implementation == "scaling":
            def fail(X):
                raise ValueError("forward pass failed with underflow; consider using implementation='log' instead")
            hmm._fit_scaling = fail
        return hmm

    monkeypatch.setattr(em, "gaussian_hmm", underflowing)
    got = _fit(sc, demos)
    assert tried == ["scaling", "log"]
    monkeypatch.setattr(em, "gaussian_hmm", _stock)
    stock = _fit(sc, demos)
    assert got.fit_report_.n_iter == stock.fit_report_.n_iter
    np.testing.assert_allclose(got.means_, stock.means_, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(got.transmat_, stock.transmat_, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("name", ["v_shape", "m_shape"])
def test_the_faster_e_step_fits_what_stock_hmmlearn_fits(name, scenario_dir, fitted, monkeypatch):
    """Our GaussianHMM subclass (batched density, scaled forward-backward, second moments)
    against hmmlearn's own class ("log" implementation): the same EM iterations and the
    same model to rounding."""
    sc, demos, ours = fitted(name)
    monkeypatch.setattr(em, "gaussian_hmm", _stock)
    stock = _fit(sc, demos)
    assert ours.fit_report_.n_iter == stock.fit_report_.n_iter
    np.testing.assert_allclose(ours.fit_report_.history, stock.fit_report_.history, rtol=1e-12)
    for attr in ("means_", "covars_", "transmat_", "startprob_", "weights_"):
        np.testing.assert_allclose(getattr(ours, attr), getattr(stock, attr), rtol=1e-9, atol=1e-12, err_msg=attr)


def test_restart_seeds_start_from_random_state_and_are_distinct_and_fixed():
    seeds = em.restart_seeds(7, 6)
    assert seeds[0] == 7 and len(set(seeds)) == 6
    assert all(type(s) is int and 0 <= s < 2**32 for s in seeds)
    assert em.restart_seeds(7, 3) == seeds[:3]  # a run's seed does not depend on how many there are
    assert em.restart_seeds(8, 6)[1:] != seeds[1:]
    # the numbers themselves are part of what a seed means: the same on every machine
    assert seeds[1] == int(np.random.SeedSequence([7, 1]).generate_state(1)[0])
    assert em.restart_seeds(None, 3) == [None, None, None]


def test_a_state_em_empties_becomes_a_self_loop_without_hmmlearn_s_warning(caplog):
    """A state no frame comes near is emptied by EM: hmmlearn logs a warning on each
    iteration that its transition row sums to 0. ``run_em`` makes the row a self-loop, so the
    warning would only alarm a user of the Python API about what is handled."""
    caplog.set_level(logging.WARNING, logger="hmmlearn")
    Z = np.random.default_rng(0).normal(size=(200, 2))
    means = np.array([[0.0, 0.0], [0.5, 0.5], [50.0, 50.0]])  # the third is far from every frame
    init = (means, np.stack([np.eye(2)] * 3), np.full(3, 1 / 3), np.full((3, 3), 1 / 3))
    hmm, post = em.run_em(Z, np.array([200]), init, n_iter=20, tol=1e-4, lam=1e-3, random_state=0)
    assert np.array_equal(hmm.transmat_[2], [0.0, 0.0, 1.0]) and np.allclose(hmm.transmat_.sum(1), 1.0)
    assert post[:, 2].max() < 1e-12
    assert not [r.getMessage() for r in caplog.records if r.name.startswith("hmmlearn")]
    # hmmlearn's other lines still reach its logger: only the lines of what run_em handles are dropped
    logging.getLogger("hmmlearn.base").warning("another line")
    assert [r.getMessage() for r in caplog.records] == ["another line"]



def test_fit_notes_collect_a_fit_warning_once_and_only_in_their_own_thread():
    """Inside ``fit_notes`` a fit's FitWarning is a note (once, however many fits say it),
    not a warning; a fit in another thread meanwhile warns as usual."""
    import threading

    from hmmr_bullet import FitWarning, TrajectoryModel

    rng = np.random.default_rng(0)
    X = [np.cumsum(rng.normal(size=(20, 2)), 0) for _ in range(2)]  # 160 numbers; 8 states: 175 parameters
    inside, outside = threading.Event(), threading.Event()
    got = {}

    def job():  # a FitWarning here is an error (the suite's filters): the job ends without notes
        try:
            with em.fit_notes() as notes:
                for seed in (0, 1):
                    TrajectoryModel(8, random_state=seed).fit(X, dt=0.1)
                inside.set()
                outside.wait(60)  # the block stays open while the other thread fits
            got["notes"] = notes
        finally:
            inside.set()

    t = threading.Thread(target=job)
    t.start()
    assert inside.wait(60)
    with pytest.warns(FitWarning, match="8 states have 175 free parameters"):
        TrajectoryModel(8, random_state=0).fit(X, dt=0.1)
    outside.set()
    t.join(60)
    assert [n[:36] for n in got.get("notes", ["(the job warned)"])] == ["8 states have 175 free parameters, m"]
