"""The table of parameters: each row's check, the table's check, a rollout's options, and the
README's table, which must be what the table renders."""

import re
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

from hmmr_bullet import DataError, ModelError
from hmmr_bullet.core import params as P
from hmmr_bullet.core.gmr import KP_DEFAULT, KP_MAX_DEFAULT, KP_MIN_DEFAULT
from hmmr_bullet.limits import MAX_SEED, MAX_STATES, MAX_STEPS

README = Path(__file__).resolve().parents[2] / "README.md"
VALID_ROLLOUT = dict(n_steps=120, tau=0.01)


def test_the_tables_share_no_name_and_every_default_passes_its_own_check():
    assert len(P.PARAMS) == len(P.MODEL_PARAMS) + len(P.ROLLOUT_PARAMS)
    for p in P.PARAMS.values():
        assert p.check(p.default) == p.default, p.name
        assert p.doc and p.doc == p.doc.strip() and "\n" not in p.doc, p.name


def test_the_stiffness_defaults_are_the_regressions():
    d = P.defaults(P.ROLLOUT_PARAMS)
    assert (d["kp"], d["kp_min"], d["kp_max"]) == (KP_DEFAULT, KP_MIN_DEFAULT, KP_MAX_DEFAULT)


def test_bounds_come_from_limits():
    assert (P.PARAMS["n_states"].low, P.PARAMS["n_states"].high) == (1, MAX_STATES)
    assert P.PARAMS["random_state"].high == MAX_SEED and P.PARAMS["n_steps"].high == MAX_STEPS


@pytest.mark.parametrize("name, value, expected", [
    ("n_states", np.int64(7), 7),
    ("n_states", 1, 1),
    ("n_states", MAX_STATES, MAX_STATES),
    ("n_init", 1, 1),
    ("n_init", P.MAX_INIT, P.MAX_INIT),
    ("tol", 1, 1.0),
    ("tol", np.float32(0.5), 0.5),
    ("prune_threshold", 0.0, 0.0),  # low is inclusive
    ("random_state", None, None),
    ("random_state", MAX_SEED, MAX_SEED),
    ("gain", "constant", "constant"),
])
def test_a_valid_value_comes_back_as_a_python_value(name, value, expected):
    out = P.PARAMS[name].check(value)
    assert out == expected and type(out) is type(expected)


@pytest.mark.parametrize("name, value, err, message", [
    ("n_states", 0, ModelError, "n_states must be an integer in [1, 500], got 0"),
    ("n_states", 2.5, ModelError, "n_states must be an integer in [1, 500], got 2.5"),
    ("n_states", 10.0, ModelError, "n_states must be an integer in [1, 500], got 10.0"),
    ("n_states", True, ModelError, "n_states must be an integer in [1, 500], got True"),
    ("n_states", None, ModelError, "n_states must be an integer in [1, 500], got None"),
    ("n_init", 0, ModelError, "n_init must be an integer in [1, 100], got 0"),
    ("n_init", 101, ModelError, "n_init must be an integer in [1, 100], got 101"),
    ("random_state", -1, ModelError, "random_state must be None or an integer in [0, 4294967295], got -1"),
    ("random_state", 2**32, ModelError, "random_state must be None or an integer"),
    ("tol", 0.0, ModelError, "tol must be a number in (0, 1e+06], got 0.0"),  # strict low
    ("tol", float("nan"), ModelError, "tol must be a number in (0, 1e+06]"),
    ("tol", 10**400, ModelError, "tol must be a number in (0, 1e+06]"),  # an int past float64
    ("tol", "small", ModelError, "tol must be a number in (0, 1e+06], got 'small'"),
    ("tol", np.bool_(True), ModelError, "tol must be"),
    ("kp", -1.0, ModelError, "kp must be a number in [0, 1e+06], got -1.0"),
    ("kp", float("inf"), ModelError, "kp must be a number in [0, 1e+06]"),
    ("bcf_gamma", 0.0, ModelError, "bcf_gamma must be a number in (0, 1], got 0.0"),
    ("n_steps", 0, DataError, "n_steps must be None or an integer in [1, 5000], got 0"),
    ("gain", "stiff", ModelError, "unknown gain 'stiff' (known: adaptive, constant)"),
    ("gain", None, ModelError, "unknown gain None (known: adaptive, constant)"),
    ("tau", -0.01, ModelError, "tau must be None or a number in [1e-06, 1], got -0.01"),
])
def test_a_bad_value_is_one_line_of_its_class(name, value, err, message):
    with pytest.raises(err) as e:
        P.PARAMS[name].check(value)
    assert type(e.value) is err and str(e.value).startswith(message) and "\n" not in str(e.value)


def test_a_message_quotes_at_most_60_characters_of_the_value():
    with pytest.raises(ModelError) as e:
        P.PARAMS["tol"].check("x" * 1000)
    assert str(e.value).endswith("...") and len(str(e.value)) < 120


def test_check_fills_defaults_in_table_order_and_refuses_unknown_names():
    out = P.check(P.MODEL_PARAMS, {"random_state": np.int64(3), "n_states": 4})
    assert list(out) == list(P.names(P.MODEL_PARAMS))
    assert out == {**P.defaults(P.MODEL_PARAMS), "n_states": 4, "random_state": 3}
    assert type(out["random_state"]) is int
    with pytest.raises(ModelError, match=r"^unknown parameter 'n_state' \(known: n_states, n_iter, "):
        P.check(P.MODEL_PARAMS, {"n_state": 4})


def test_check_names_the_place_and_can_force_the_class():
    with pytest.raises(ModelError, match=r"^metadata params 'n_steps' must be None or an integer"):
        P.check(P.ROLLOUT_PARAMS, {"n_steps": -1}, "metadata params '{name}'", error=ModelError)
    with pytest.raises(DataError, match=r"^n_steps must"):
        P.check(P.ROLLOUT_PARAMS, {"n_steps": -1})


def test_rollout_options_resolve_defaults_from_the_table():
    opts = P.check_rollout_options(**VALID_ROLLOUT)
    assert isinstance(opts, P.RolloutOptions)
    assert [f.name for f in fields(P.RolloutOptions)] == list(P.names(P.ROLLOUT_PARAMS))
    expected = {**P.defaults(P.ROLLOUT_PARAMS), **VALID_ROLLOUT}
    assert {f.name: getattr(opts, f.name) for f in fields(opts)} == expected
    opts = P.check_rollout_options(n_steps=np.int64(1), tau=1, gain="constant", kp=0, bcf_gamma=1)
    assert (opts.n_steps, opts.tau, opts.kp, opts.bcf_gamma) == (1, 1.0, 0.0, 1.0)
    assert type(opts.n_steps) is int and type(opts.tau) is float


# rollout()'s checks: classes and messages as the rollout has raised them
@pytest.mark.parametrize("change, err, message", [
    ({"gain": "stiff"}, ModelError, "unknown gain 'stiff' (known: adaptive, constant)"),
    ({"position_given": "x"}, ModelError,
     "unknown position_given 'x' (known: estimated_velocity, current_velocity)"),
    ({"tau": 0.0}, ModelError, "tau must be a number in [1e-06, 1], got 0.0"),
    ({"tau": None}, ModelError, "tau must be a number in [1e-06, 1], got None"),  # resolved by the caller
    ({"tau": float("nan")}, ModelError, "tau must be a number in [1e-06, 1]"),
    ({"tau": 1.5}, ModelError, "tau must be a number in [1e-06, 1], got 1.5"),
    ({"kp": -1}, ModelError, "kp must be a number in [0, 1e+06]"),
    ({"kp_min": float("inf")}, ModelError, "kp_min must be a number in [0, 1e+06]"),
    ({"kp_max": "200"}, ModelError, "kp_max must be a number in [0, 1e+06]"),
    ({"kp_min": 300.0}, ModelError, "kp_min = 300.0 exceeds kp_max = 200.0"),
    ({"kp_min": 10.0, "kp_max": 5}, ModelError, "kp_min = 10.0 exceeds kp_max = 5.0"),
    ({"n_steps": 0}, DataError, "n_steps must be an integer in [1, 5000], got 0"),
    ({"n_steps": MAX_STEPS + 1}, DataError, "n_steps must be an integer in [1, 5000]"),
    ({"n_steps": True}, DataError, "n_steps must be an integer in [1, 5000], got True"),
    ({"n_steps": 10.0}, DataError, "n_steps must be an integer in [1, 5000], got 10.0"),
    ({"n_steps": None}, DataError, "n_steps must be an integer in [1, 5000], got None"),
    ({"bcf_gamma": 0.0}, ModelError, "bcf_gamma must be a number in (0, 1]"),
    ({"bcf_threshold": 1.5}, ModelError, "bcf_threshold must be a number in [0, 1]"),
    ({"gian": "constant"}, ModelError, "unknown rollout option 'gian' (known: n_steps, tau, gain, "),
])
def test_bad_rollout_options(change, err, message):
    with pytest.raises(err) as e:
        P.check_rollout_options(**{**VALID_ROLLOUT, **change})
    assert type(e.value) is err and str(e.value).startswith(message)


def test_n_steps_and_tau_are_required_by_a_rollout():
    with pytest.raises(DataError, match="n_steps must be an integer"):
        P.check_rollout_options(tau=0.01)
    with pytest.raises(ModelError, match=r"tau must be a number in \[1e-06, 1\]"):
        P.check_rollout_options(n_steps=10)


def test_a_param_is_declared_consistently():
    with pytest.raises(ValueError, match="kind must be one of"):
        P.Param("x", "bool")
    with pytest.raises(ValueError, match="takes choices"):
        P.Param("x", "str")
    with pytest.raises(ValueError, match="takes choices"):
        P.Param("x", "int", 0, 1, choices=("a",))


def test_numpydoc_entries():
    text = P.numpydoc(P.MODEL_PARAMS)
    entries = re.findall(r"^    (\w+) : (.+)$", text, flags=re.M)
    assert [n for n, _ in entries] == list(P.names(P.MODEL_PARAMS))
    assert ("random_state", "int or None, default=None") in entries and ("tol", "float, default=0.01") in entries
    assert "Range: [1, 500]." in text and all(len(line) <= 100 for line in text.splitlines())


def _readme_table() -> str:
    text = README.read_text(encoding="utf-8")
    m = re.search(r"<!-- parameters: rendered by hmmr_bullet\.core\.params\.markdown_table\(\);.*?-->\n(.*?)"
                  r"<!-- end of parameters -->", text, flags=re.S)
    assert m, "README: the parameters table's markers are missing"
    return m.group(1)


def test_the_readme_holds_exactly_the_rendered_table():
    assert _readme_table() == P.markdown_table()


def test_the_rendered_table_has_one_row_per_parameter():
    rows = P.markdown_table().splitlines()[2:]
    assert [r.split(" | ")[0].strip("| `") for r in rows] == list(P.PARAMS)
    by_name = {r.split(" | ")[0].strip("| `"): r.split(" | ") for r in rows}
    assert by_name["tol"][1:5] == ["model", "float", "(0, 10^6]", "0.01"]
    assert by_name["random_state"][3:5] == ["[0, 4,294,967,295] or None", "None"]
    assert by_name["gain"][3:5] == ["`adaptive`, `constant`", "`adaptive`"]
    assert by_name["tau"][1:4] == ["reproduction", "float", "[10^-6, 1] or None"]
