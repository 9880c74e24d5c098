"""The compiled rollout against the numpy reference (docs/algorithm.md section 4):
the same numbers to 1e-9 relative, the same types followed, the same fallback counts."""

import copy
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hmmr_bullet import METHODS, ModelError
from hmmr_bullet.core import blocks, kernel, metrics
from hmmr_bullet.core.activation import RULES, SHIPPED, Calinon, compiled_twins, register
from hmmr_bullet.core.controller import bound
from hmmr_bullet.core.rollout import rollout

RTOL = 1e-9
#: a full block and 5 lone starts: the comparisons below run both builds of the loop
BOTH_BUILDS = kernel.LANES + 5


def starts_around(model, n, seed, margin=0.3):
    """``n`` seeded start points in the box of the state centres, widened by ``margin`` of its size."""
    c = model.means_[:, :model.n_dim_]
    lo, hi = c.min(0), c.max(0)
    pad = margin * (hi - lo)
    return np.random.default_rng(seed).uniform(lo - pad, hi + pad, size=(n, model.n_dim_))


def both(model, starts, method, **kw):
    return (rollout(model, starts, method, engine="numpy", **kw),
            rollout(model, starts, method, engine="compiled", **kw))


def assert_same(ref, got, what=""):
    scale = np.abs(ref.x).max()
    np.testing.assert_allclose(got.x, ref.x, rtol=RTOL, atol=RTOL * scale, err_msg=f"x {what}")
    np.testing.assert_allclose(got.xdot, ref.xdot, rtol=RTOL, atol=RTOL * np.abs(ref.xdot).max(),
                               err_msg=f"xdot {what}")
    if ref.h is not None:
        np.testing.assert_allclose(got.h, ref.h, rtol=RTOL, atol=RTOL, err_msg=f"h {what}")
    np.testing.assert_array_equal(got.fallback_steps, ref.fallback_steps, err_msg=f"fallback {what}")


@pytest.mark.parametrize("name", ["s_shape", "v_shape"])
@pytest.mark.parametrize("method", METHODS)
def test_same_numbers_as_the_numpy_loop(fitted, name, method):
    sc, _, model = fitted(name, 0)
    pts = np.vstack([[s.point for s in sc.starts], starts_around(model, 40, seed=1)])
    ref, got = both(model, pts, method, n_steps=sc.reproduction.n_steps, tau=sc.tau,
                    **sc.reproduction.rollout_options())
    assert_same(ref, got, f"{name} {method}")
    assert np.abs(ref.x[:, -1] - ref.x[:, 0]).max() > 0.1 * np.ptp(model.means_[:, :model.n_dim_])  # it moved


@pytest.mark.parametrize("method", METHODS)
def test_same_types_followed_and_fallbacks_on_thousands_of_starts(fitted, method):
    # 2,500 starts: 78 full blocks of LANES and 4 lone starts, both builds of the loop
    sc, _, model = fitted("s_shape", 0)
    pts = starts_around(model, 2_500, seed=2)
    ref, got = both(model, pts, method, n_steps=sc.reproduction.n_steps, tau=sc.tau, record_h=False,
                    **sc.reproduction.rollout_options())
    assert_same(ref, got, method)
    paths = [t.dense() for t in sc.types]
    dist = [metrics.mean_distances(r.x, paths) for r in (ref, got)]
    # A start whose run stays nearest to a stretch the types share is exactly as close to
    # both (a tie: rounding decides it, in either loop); every other start must agree.
    top2 = np.sort(dist[0], axis=1)[:, :2]
    decided = top2[:, 1] - top2[:, 0] > RTOL * np.abs(ref.x).max()
    assert decided.mean() > 0.99
    followed = dist[1].argmin(axis=1)  # = metrics.types_followed(got.x, paths)
    np.testing.assert_array_equal(followed[decided], dist[0].argmin(axis=1)[decided])
    assert len(np.unique(followed)) == len(paths)  # every type is followed from somewhere


@pytest.mark.parametrize("options", [dict(gain="constant", kp=80.0), dict(position_given="current_velocity"),
                                     dict(kp_min=20.0, kp_max=120.0)])
@pytest.mark.parametrize("method", ["gmm", "calinon", "hmmr", "bcf"])
def test_controller_options_match(fitted, method, options):
    sc, _, model = fitted("v_shape", 0)
    ref, got = both(model, starts_around(model, BOTH_BUILDS, seed=3), method, n_steps=80, tau=sc.tau, **options)
    assert_same(ref, got, f"{method} {options}")


@pytest.mark.parametrize("method", METHODS)
def test_one_dimension_and_far_starts(method):
    # 1-D data with 4 states; starts 30 and 300 units away, log densities of -1e7 and below
    from hmmr_bullet import TrajectoryModel

    rng = np.random.default_rng(4)
    t = np.linspace(0, 1, 60)
    x = np.concatenate([np.sin(3 * t) + 0.01 * rng.normal(size=60) for _ in range(3)])[:, None]
    v = np.gradient(x[:, 0], t[1] - t[0])[:, None]
    model = TrajectoryModel(4, random_state=0).fit(x, dt=t[1] - t[0], velocities=v, lengths=[60] * 3)
    # the far starts share a block with near ones
    pts = np.vstack([[[0.2], [0.9], [30.0], [-300.0]], np.linspace(-1.5, 1.5, BOTH_BUILDS - 4)[:, None]])
    ref, got = both(model, pts, method, n_steps=50, tau=0.01)
    assert_same(ref, got, method)
    assert np.isfinite(got.x).all() and np.abs(got.x[2:4, -1] - pts[2:4]).min() > 0.1  # finite, and it moved


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("dead", ["every row", "one row"])
def test_degenerate_transitions_fall_back_the_same(fitted, method, dead):
    # Log weights are finite however far a start is; they are all -inf only where the
    # transitions allow no state: rows of A set to 0 (the rollout then uses gmm weights)
    _, _, base = fitted("v_shape", 0)
    m = copy.deepcopy(base)
    m.transmat_ = np.zeros_like(m.transmat_) if dead == "every row" else m.transmat_.copy()
    if dead == "one row":
        m.transmat_[int(np.argmax(m.startprob_))] = 0.0
    # some lanes of a block fall back and others not
    pts = np.vstack([m.means_[np.argmax(m.startprob_), :m.n_dim_], starts_around(m, BOTH_BUILDS - 1, seed=5)])
    ref, got = both(m, pts, method, n_steps=30, tau=0.01)
    assert_same(ref, got, f"{method} {dead}")
    if method != "gmm" and (dead == "every row" or method == "hmmr_eq3"):
        assert ref.fallback_steps.max() > 0


def test_threads_split_the_starts_without_changing_a_bit(fitted):
    sc, _, model = fitted("s_shape", 0)
    pts = starts_around(model, 300, seed=6)
    one = rollout(model, pts, "calinon", n_steps=60, tau=sc.tau)
    two = rollout(model, pts, "calinon", n_steps=60, tau=sc.tau, threads=2)
    for a, b in ((one.x, two.x), (one.xdot, two.xdot), (one.h, two.h), (one.fallback_steps, two.fallback_steps)):
        np.testing.assert_array_equal(a, b)


def test_a_rule_whose_step_is_newer_than_its_twin_and_the_two_hmm_variant_run_in_numpy(fitted):
    sc, demos, model = fitted("v_shape", 0)

    class Damped(Calinon):  # changes step() only: calinon's compiled twin would compute calinon
        name = "damped_test"

        def step(self, h, log_h, log_n, belief=None):
            return super().step(h, log_h, log_n) + 0.5 * log_n

    register(Damped)
    try:
        assert not compiled_twins(Damped) and compiled_twins(Calinon)
        rule = RULES["damped_test"](np.log(model.weights_), model.startprob_, model.transmat_)
        assert not kernel.supports(rule) and kernel.supports(Calinon(np.log(model.weights_), model.startprob_,
                                                                      model.transmat_))
        ref, got = both(model, starts_around(model, 4, seed=7), "damped_test", n_steps=40, tau=sc.tau)
        np.testing.assert_array_equal(got.x, ref.x)
        assert not np.allclose(got.x, rollout(model, starts_around(model, 4, seed=7), "calinon", n_steps=40,
                                              tau=sc.tau).x)
    finally:
        del RULES["damped_test"]
    assert not kernel.supports(rule, acc=(None, rule))


class Sharp(Calinon):
    """A user's rule with its compiled twin: calinon with the densities counted twice."""

    name = "sharp_test"

    def step(self, h, log_h, log_n, belief=None):
        return super().step(h, log_h, log_n) + log_n

    @staticmethod
    @blocks.compiled
    def kernel_step(a, ln, h, log_h, log_alpha, star_prev, star, m, R, w):
        blocks.predict(a, ln, h, R.transmat, w)
        for i in range(a.shape[0]):
            for b in range(w):
                a[i, b] += ln[i, b]


def test_a_registered_rule_with_its_twin_runs_compiled(fitted):
    # the loop is not built again: the new twin is compiled on its own and called by its
    # address, in a block and for a lone start; the twin it inherits is the shipped one
    sc, _, model = fitted("v_shape", 0)
    shipped = kernel.build()
    register(Sharp)
    try:
        rule = Sharp(np.log(model.weights_), model.startprob_, model.transmat_)
        assert compiled_twins(Sharp) and kernel.supports(rule)
        starts = np.vstack([starts_around(model, kernel.LANES, seed=3),
                            model.means_[int(np.argmax(model.startprob_)), :model.n_dim_] + 0.3])
        ref, got = both(model, starts, "sharp_test", n_steps=60, tau=sc.tau)
        assert_same(ref, got, "sharp_test")
        assert np.abs(got.x - rollout(model, starts, "calinon", n_steps=60, tau=sc.tau).x).max() > 1e-6
        policy = model.policy("sharp_test", tau=sc.tau, engine="compiled")  # and the tick
        policy.reset(starts[-1])
        x = starts[-1]
        for t in range(1, 60):
            x, _ = policy.step(x)
            np.testing.assert_allclose(x, ref.x[-1, t], rtol=RTOL, atol=RTOL * np.abs(ref.x).max())
        first, step = kernel._codes(shipped, Sharp)
        assert shipped.twins[first] is Calinon.kernel_first and step > len(shipped.twins)
        codes, (own,) = shipped.registered[Sharp]
        assert kernel.build() is shipped and codes == (first, step) and own.signatures == [kernel.TWIN_ARGS]
        assert own.stats.cache_path is None  # compiled here, never cached on disk
    finally:
        del RULES["sharp_test"]
    assert not kernel.supports(rule)


def _densities_twice(a, ln, h, log_h, log_alpha, star_prev, star, m, R, w):
    """Sharp's twin as a plain function."""
    blocks.predict(a, ln, h, R.transmat, w)
    for i in range(a.shape[0]):
        for b in range(w):
            a[i, b] += ln[i, b]


@pytest.mark.parametrize("form", ["plain function", "eager signature", "cache=True"])
def test_a_twin_in_any_form_numba_takes_runs_by_address_and_never_from_a_disk_cache(fitted, form):
    from numba import njit, types

    twin = {"plain function": lambda: _densities_twice,
            "eager signature": lambda: njit(types.void(*kernel.TWIN_ARGS), **blocks.JIT)(_densities_twice),
            "cache=True": lambda: njit(cache=True, **blocks.JIT)(_densities_twice)}[form]()
    rule = type("SharpAgain", (Sharp,), {"name": "sharp_again_test", "step": Sharp.step,
                                           "kernel_step": staticmethod(twin)})
    sc, _, model = fitted("v_shape", 0)
    starts = starts_around(model, kernel.LANES + 1, seed=5)
    register(rule)
    try:
        ref, got = both(model, starts, "sharp_again_test", n_steps=40, tau=sc.tau)
        assert_same(ref, got, form)  # numpy's is Sharp's rule: the twin ran, in a block and alone
        codes, owners = kernel.build().registered[rule]
        assert codes[1] > len(kernel.build().twins) and all(f.stats.cache_path is None for f in owners)
    finally:
        del RULES["sharp_again_test"]


def test_a_twin_that_returns_a_value_is_refused_in_one_line(fitted):
    def returns(a, ln, h, log_h, log_alpha, star_prev, star, m, R, w):
        blocks.predict(a, ln, h, R.transmat, w)
        return 1.0

    rule = type("Returns", (Calinon,), {"name": "returns_test", "step": Calinon.step,
                                        "kernel_step": staticmethod(returns)})
    sc, _, model = fitted("v_shape", 0)
    register(rule)
    try:
        with pytest.raises(ModelError, match=r"^rule 'returns_test': its compiled twin 'returns' returns float64; "):
            rollout(model, model.means_[0, :model.n_dim_], "returns_test", n_steps=5, tau=sc.tau)
    finally:
        del RULES["returns_test"]


def test_a_twin_that_does_not_compile_is_named_in_one_line(fitted, uncompilable_rule):
    sc, _, model = fitted("v_shape", 0)
    with pytest.raises(ModelError, match=rf"^rule '{uncompilable_rule}': its compiled twin 'kernel_step' does not "
                                         r"compile for the loop's arguments: Unknown attribute 'no_such_field'"):
        rollout(model, model.means_[0, :model.n_dim_], uncompilable_rule, n_steps=5, tau=sc.tau)


def test_the_cache_salt_covers_every_file_the_loop_is_compiled_from(monkeypatch):
    seen = {}

    def spy(files, extra=""):
        seen["files"], seen["extra"] = list(files), extra
        return 1

    monkeypatch.setattr(kernel, "source_salt", spy)
    monkeypatch.setattr(kernel, "_build", None)
    kernel.build()
    files = {Path(f).resolve() for f in seen["files"]}
    core = Path(kernel.__file__).resolve().parent
    assert {core / "kernel.py", core / "stages.py", core / "blocks.py", core / "activation.py"} <= files
    assert all(r.__qualname__ in seen["extra"] for r in SHIPPED)
    monkeypatch.undo()
    kernel._build = None  # the real salt again


def test_source_salt_follows_content_not_time_stamps(tmp_path):
    a, b = tmp_path / "a.py", tmp_path / "b.py"
    a.write_text("x = 1\n")
    b.write_text("y = 2\n")
    s = kernel.source_salt([a, b])
    assert s == kernel.source_salt([a, b]) and 0 <= s < 2**63
    assert kernel.source_salt([a, b], extra="rules") != s
    b.write_text("y = 3\n")  # same size
    assert kernel.source_salt([a, b]) != s
    assert kernel.source_salt([a, tmp_path / "missing.py"]) is None


ENTRY = """
from numba import njit
import helper
from hmmr_bullet.core.kernel import source_salt
value = helper.value
def _salted(salt):
    @njit(cache=True)
    def run():
        return value() + 0 * salt
    return run
def _plain(salt):
    @njit(cache=True)
    def run():
        return value() + 0 * salt
    return run
for run in (_salted(source_salt([helper.__file__, __file__])), _plain(0)):
    print(run(), sum(run.stats.cache_hits.values()))
"""


def test_an_edit_to_a_file_the_entry_calls_into_is_recompiled(tmp_path):
    # numba checks only the cached function's own file: an edit elsewhere (here helper.py,
    # same size and time stamp) is seen only through the salt, which is a closure value and so
    # part of numba's cache key. The unsalted entry shows what happens without it.
    (tmp_path / "entry.py").write_text(ENTRY)
    helper = tmp_path / "helper.py"
    helper.write_text("from numba import njit\n\n@njit\ndef value():\n    return 1.0\n")
    stamp = helper.stat().st_mtime_ns
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), "PYTHONPATH": os.pathsep.join(
        [str(tmp_path), str(Path(kernel.__file__).resolve().parents[2])])}

    def run():  # [(value, cache hits)] of the salted entry and the plain one
        out = subprocess.run([sys.executable, str(tmp_path / "entry.py")], capture_output=True, text=True,
                             env=env, check=True).stdout.split()
        return [(float(out[0]), int(out[1])), (float(out[2]), int(out[3]))]

    assert run() == [(1.0, 0), (1.0, 0)]  # compiled
    assert run() == [(1.0, 1), (1.0, 1)]  # loaded from the cache
    helper.write_text("from numba import njit\n\n@njit\ndef value():\n    return 2.0\n")
    os.utime(helper, ns=(stamp, stamp))
    assert run() == [(2.0, 0), (1.0, 1)]  # the salted entry is compiled again; the plain one is stale


def test_divergence_is_reported_from_the_compiled_loop(fitted):
    _, _, base = fitted("v_shape", 0)
    m = copy.deepcopy(base)
    m.means_ = m.means_.copy()
    m.means_[:, m.n_dim_:] = 1e306  # velocities near the float64 limit: x overflows in a few steps
    m._regression = None
    for engine in ("numpy", "compiled"):
        # the bound stops the path at the grown box of the demonstrations ...
        r = rollout(m, m.means_[:1, :m.n_dim_], "gmm", n_steps=20, tau=0.01, engine=engine)
        lo, hi = bound(m)
        assert np.all((r.x >= lo) & (r.x <= hi)) and r.bound_steps[0] >= 19
    m.bounds_ = None  # ... and a model without one (saved before it existed) overflows
    for engine in ("numpy", "compiled"):
        with pytest.raises(ModelError, match=r"rollout diverged: start 0 .* became non-finite at step \d"):
            rollout(m, m.means_[:1, :m.n_dim_], "gmm", n_steps=20, tau=0.01, engine=engine)
    with pytest.raises(ModelError, match="unknown engine 'jax'"):
        rollout(base, base.means_[:1, :base.n_dim_], engine="jax", n_steps=10, tau=0.01)
    with pytest.raises(ModelError, match="threads must be a positive integer"):
        rollout(base, base.means_[:1, :base.n_dim_], threads=0, n_steps=10, tau=0.01)


@pytest.mark.parametrize("method", METHODS)
def test_both_engines_stop_on_the_bound_and_saturate_alike(fitted, method):
    # mean velocities 30x those demonstrated: paths run into the bound, with saturated
    # regression terms on the way, from inside the box and from beyond it
    _, _, base = fitted("v_shape", 0)
    m = copy.deepcopy(base)
    m.means_ = m.means_.copy()
    m.means_[:, m.n_dim_:] *= 30.0
    m._regression = None
    lo, hi = bound(m)
    starts = np.vstack([m.means_[:, :m.n_dim_], [hi + 1.0, lo - 2.0]])
    a, b = (rollout(m, starts, method, n_steps=80, tau=0.01, engine=e) for e in ("compiled", "numpy"))
    assert (b.bound_steps > 0).sum() >= 4  # the bound is exercised, in both engines alike below
    np.testing.assert_array_equal(a.bound_steps, b.bound_steps)
    np.testing.assert_allclose(a.x, b.x, rtol=1e-9, atol=1e-9 * np.abs(b.x).max())
    np.testing.assert_allclose(a.xdot, b.xdot, rtol=1e-9, atol=1e-9 * np.abs(b.xdot).max())
    eps = 1e-12 * np.abs(b.x).max()  # the box is applied in shifted coordinates: a rounding of the origin
    inside = np.all((b.x >= lo - eps) & (b.x <= hi + eps), axis=2)
    assert inside[:-2].all()  # from inside, never out
    far = np.linalg.norm(np.maximum(0, np.maximum(lo - b.x[-2:], b.x[-2:] - hi)), axis=2)
    assert np.all(np.diff(far, axis=1) <= 1e-12)  # from beyond, never farther


def test_a_start_runs_the_same_alone_in_any_lane_and_block(fitted):
    # starts run in blocks of kernel.LANES, one per SIMD lane, the rest one at a time or as a
    # padded block: a start's numbers must not depend on its lane, its block, the block's
    # width, the padding or its neighbours
    sc, _, model = fitted("s_shape", 0)
    pts = starts_around(model, 2 * kernel.LANES + 5, seed=8)  # two full blocks and 5 one at a time
    for method in METHODS:
        ref = rollout(model, pts, method, n_steps=40, tau=sc.tau)
        for n in (len(pts), kernel.LANES + kernel.PAD_FROM):  # ... and one full block and a padded one
            order = np.random.default_rng(n).permutation(n)
            shuffled = rollout(model, pts[:n][order], method, n_steps=40, tau=sc.tau)
            for a, b in ((ref.x, shuffled.x), (ref.xdot, shuffled.xdot), (ref.h, shuffled.h),
                         (ref.fallback_steps, shuffled.fallback_steps)):
                np.testing.assert_array_equal(a[:n][order], b, err_msg=f"{method}, {n} starts")
        for i in (0, kernel.LANES - 1, len(pts) - 1):
            alone = rollout(model, pts[i], method, n_steps=40, tau=sc.tau)
            np.testing.assert_array_equal(alone.x[0], ref.x[i], err_msg=f"{method} start {i}")
            np.testing.assert_array_equal(alone.xdot[0], ref.xdot[i], err_msg=f"{method} start {i}")
            np.testing.assert_array_equal(alone.h[0], ref.h[i], err_msg=f"{method} start {i}")


def test_warm_loads_both_builds_of_the_loop():
    # `kernel.main()` (the Makefile's install step) must compile every
    # build a rollout can use, or the first large batch after an install compiles it
    code = ("from hmmr_bullet.core import kernel; kernel.warm(); b = kernel.build(); "
            "print(len(b.run_block.signatures), len(b.run_one.signatures), b.salt is not None)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["1", "1", "True"]
