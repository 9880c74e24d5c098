"""The compiled blocks of the loop: exp and log written out so that the lane loops vectorise."""

import math

import numpy as np

from hmmr_bullet.core import blocks


def assert_within_an_ulp(got, ref):
    """Within 1.1 units of the last place of ``ref`` (2^-1074 for subnormals and 0) where
    ``ref`` is finite; the same inf, -inf or NaN where it is not."""
    finite = np.isfinite(ref)
    assert (np.abs(got[finite] - ref[finite]) / np.spacing(np.abs(ref[finite]))).max() <= 1.1
    np.testing.assert_array_equal(got[~finite], ref[~finite])


def _libm_exp(v: float) -> float:
    try:
        return math.exp(v)
    except OverflowError:
        return math.inf


def _libm_log(v: float) -> float:
    if v != v or v < 0:
        return math.nan
    return -math.inf if v == 0 else math.log(v)


def test_exp_and_log_are_the_c_librarys_to_an_ulp():
    # against math.exp / math.log (the C library's; numpy's own SIMD exp differs from it on
    # ~5 % of inputs), over the whole range, on the scalar path; the vectorised copies inside
    # the loop are held to the numpy reference by the rollout tests
    rng = np.random.default_rng(9)
    special = [0.0, -0.0, 1.0, -1.0, np.inf, -np.inf, 5e-324, 2.2250738585072014e-308, 1.7976931348623157e308]
    x = np.concatenate([rng.uniform(-745.2, 709.8, 20_000), rng.uniform(-1.0, 1.0, 2000),
                        rng.uniform(-1e-12, 1e-12, 200),
                        [-708.4, -745.1, -745.2, -1400.0, -1e300, 709.78, 709.79, 1400.0, 1e300], special])
    assert_within_an_ulp(np.array([blocks.exp(v) for v in x]), np.array([_libm_exp(v) for v in x]))
    assert np.isnan(blocks.exp(np.nan))
    # log: 2^-1074 ... 2^1024, near 1 (where relative accuracy is hardest), special values
    y = np.concatenate([10.0 ** rng.uniform(-323.5, 308.2, 20_000), 1.0 + rng.uniform(-1e-3, 1e-3, 2000),
                        1.0 + rng.uniform(-1e-13, 1e-13, 200), rng.uniform(1.0, 12.0, 2000), special])
    assert_within_an_ulp(np.array([blocks.log(v) for v in y]), np.array([_libm_log(v) for v in y]))
    assert np.isnan(blocks.log(np.nan))
