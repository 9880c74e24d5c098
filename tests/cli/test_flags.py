"""CLI flags made from the table of parameters: names, checks, defaults and help."""

import argparse
import re

import pytest

from hmmr_bullet import TrajectoryModel
from hmmr_bullet.cli.flags import add_param_flags, flag_name, param_kwargs, param_type
from hmmr_bullet.core.params import MODEL_PARAMS, PARAMS, ROLLOUT_PARAMS

FIT = ("n_states", "random_state", "velocity_window")


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise ValueError(message)


def _fit_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="t")
    add_param_flags(p, MODEL_PARAMS, FIT, flags={"random_state": "--seed"}, defaults={"random_state": 0})
    return p


def test_the_fit_flags_parse_into_the_estimators_arguments():
    args = _fit_parser().parse_args(["--n-states", "6", "--seed", "3", "--velocity-window", "9"])
    kw = param_kwargs(args, MODEL_PARAMS, FIT)
    assert kw == {"n_states": 6, "random_state": 3, "velocity_window": 9}
    assert TrajectoryModel(**kw).get_params()["random_state"] == 3


def test_defaults_are_the_tables_unless_the_command_says():
    args = _fit_parser().parse_args([])
    assert param_kwargs(args, MODEL_PARAMS, FIT) == {"n_states": 10, "random_state": 0, "velocity_window": 0}
    p = _Parser(prog="t")
    add_param_flags(p, MODEL_PARAMS)
    assert param_kwargs(p.parse_args([]), MODEL_PARAMS) == {q.name: q.default for q in MODEL_PARAMS}


@pytest.mark.parametrize("argv, message", [
    (["--n-states", "0"], "argument --n-states: expected an integer in [1, 500], got '0'"),
    (["--n-states", "2.5"], "argument --n-states: expected an integer in [1, 500], got '2.5'"),
    (["--velocity-window", "-3"], "argument --velocity-window: expected an integer in [0, 201], got '-3'"),
    (["--velocity-window", "4"],  # the row's rule, beyond its range
     "argument --velocity-window: 4: give an odd number of samples from 3 (or 0: about T/10)"),
    (["--seed", "4294967296"], "argument --seed: expected an integer in [0, 4294967295], got '4294967296'"),
])
def test_a_bad_value_names_the_flag_and_the_range(argv, message):
    with pytest.raises(ValueError) as e:
        _fit_parser().parse_args(argv)
    assert str(e.value) == message


def test_number_and_choice_flags():
    p = _Parser(prog="t")
    add_param_flags(p, ROLLOUT_PARAMS, ("tau", "kp", "bcf_gamma", "gain"))
    args = p.parse_args(["--tau", "0.02", "--kp", "80", "--gain", "constant"])
    assert (args.tau, args.kp, args.bcf_gamma, args.gain) == (0.02, 80.0, 0.5, "constant")
    for argv, message in ((["--tau", "0"], "expected a number in [1e-06, 1], got '0'"),
                          (["--kp", "nan"], "expected a number in [0, 1e+06], got 'nan'"),
                          (["--bcf-gamma", "0"], "expected a number in (0, 1], got '0'"),
                          (["--gain", "stiff"], "invalid choice: 'stiff'")):
        with pytest.raises(ValueError, match=re.escape(message)):
            p.parse_args(argv)


def test_help_is_the_rows_meaning_and_default():
    p = _fit_parser()
    actions = {a.dest: a for a in p._actions}
    assert actions["n_states"].help == f"{PARAMS['n_states'].doc} (default 10)"
    assert actions["random_state"].help.endswith("(default 0)") and actions["random_state"].metavar == "SEED"
    assert actions["n_states"].metavar == "K" and actions["n_states"].option_strings == ["--n-states"]
    assert "seed of k-means and EM" in p.format_help()  # argparse formats every help text


def test_flag_names_and_bad_declarations():
    assert flag_name(PARAMS["velocity_window"]) == "--velocity-window"
    assert flag_name(PARAMS["random_state"], {"random_state": "--seed"}) == "--seed"
    with pytest.raises(ValueError, match="no parameter 'colour'"):
        add_param_flags(_Parser(), MODEL_PARAMS, ("colour",))
    with pytest.raises(ValueError, match="choices"):
        param_type(PARAMS["gain"])
    from hmmr_bullet import ModelError
    with pytest.raises(ModelError, match="random_state must be"):  # a command's default is in the range
        add_param_flags(_Parser(), MODEL_PARAMS, ("random_state",), defaults={"random_state": -1})
