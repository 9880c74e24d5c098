"""A range is checked and worded one way: by a model parameter, a scenario key and a flag alike."""

import argparse
import math

import pytest

from hmmr_bullet.cli.flags import number_type, param_type
from hmmr_bullet.core.params import PARAMS
from hmmr_bullet.errors import ModelError, ScenarioError
from hmmr_bullet.interval import Interval, pretty
from hmmr_bullet.scenario.schema import Field, param_field, validate


@pytest.mark.parametrize("interval, inside, outside, words", [
    (Interval("int", 1, 500), [1, 500], [0, 501], "an integer in [1, 500]"),
    (Interval("float", 0.0, 1.0, strict_low=True), [1e-300, 1.0], [0.0, 1.0000001, math.nan], "a number in (0, 1]"),
    (Interval("float", 0.0, strict_low=True), [1e300], [0.0, -1.0, math.inf, math.nan], "a finite number > 0"),
    (Interval("float", high=5.0), [-1e300, 5.0], [5.5, -math.inf], "a finite number <= 5"),
    (Interval("float"), [0.0, -1e300], [math.inf, math.nan], "a finite number"),
])
def test_holds_and_describe(interval, inside, outside, words):
    assert all(interval.holds(v) for v in inside) and not any(interval.holds(v) for v in outside)
    assert interval.describe() == words


def test_pretty_writes_numbers_for_people():
    assert [pretty(4294967295, "int"), pretty(1000.0), pretty(1e6), pretty(1e-12), pretty(2.5e-7), pretty(0.01)] == \
        ["4,294,967,295", "1,000", "10^6", "10^-12", "2.5 x 10^-7", "0.01"]
    assert Interval("float", 0.0, 1e6, True).words(pretty) == "in (0, 10^6]"


@pytest.mark.parametrize("name, bad", [("tol", 0.0), ("n_states", 0), ("bcf_gamma", 2.0), ("kp", -1.0)])
def test_a_parameter_s_range_reads_the_same_in_the_model_the_scenario_and_the_cli(name, bad):
    p = PARAMS[name]
    with pytest.raises(ModelError) as model:
        p.check(bad)
    with pytest.raises(ScenarioError) as scenario:
        validate({name: bad}, {name: param_field(p)}, "[model]", "x.toml")
    with pytest.raises(argparse.ArgumentTypeError) as flag:
        param_type(p)(str(bad))
    words = p.interval.describe()
    assert f"must be {words}, got" in str(model.value)
    assert f"x.toml: [model] {name}: expected {words}, got" in str(scenario.value)
    assert str(flag.value) == f"expected {words}, got {str(bad)!r}"


def test_a_vector_key_s_entries_and_a_flag_s_number_share_the_interval():
    f = Field("vector", length=3, low=0.0, strict_low=True, high=10.0)
    with pytest.raises(ScenarioError, match=r"^x\.toml: \[robot\] size: expected an array of 3 numbers, each in \(0, 10\]"):
        validate({"size": [1.0, 0.0, 1.0]}, {"size": f}, "[robot]", "x.toml")
    parse = number_type(f.interval)
    assert parse("10") == 10.0
    with pytest.raises(argparse.ArgumentTypeError, match=r"^expected a number in \(0, 10\], got '0'$"):
        parse("0")
    # an entry without bounds is a coordinate's
    assert Field("vector", length=2).interval.describe() == "a number in [-1e+06, 1e+06]"


def test_accepts_any_real_number_of_python_or_numpy_and_nothing_else():
    import numpy as np

    real = Interval("float", 0.0, 1e6, strict_low=True)
    assert all(real.accepts(v) for v in (1, 0.5, np.float32(0.5), np.int64(3), 1e6))
    assert not any(real.accepts(v) for v in (True, np.bool_(True), "0.5", None, 10**400, 0, math.nan, [1.0]))
    assert not real.holds(10**400)  # an int past float64: not an OverflowError
    whole = Interval("int", 1, 10)
    assert whole.accepts(np.int32(3)) and not whole.accepts(2.0) and not whole.accepts(11)
