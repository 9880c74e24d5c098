"""One registry of methods: a rule registered at run time is a method everywhere, with no
other file touched."""

import csv

import pytest

from hmmr_bullet.cli import main
from hmmr_bullet.core.activation import RULES, ActivationRule, register


class Nearest(ActivationRule):
    """A toy rule: the position density alone, ``h_i ~ N_i(x_t)`` (no weights, no transitions)."""

    name = "toy_nearest"

    def first(self, log_n, belief=None):
        return log_n

    def step(self, h, log_h, log_n, belief=None):
        return log_n


@pytest.fixture
def toy_rule():
    register(Nearest)
    yield Nearest.name
    del RULES[Nearest.name]


def _methods(path):
    with open(path, newline="") as f:
        return {r["method"] for r in csv.DictReader(f)}


def test_a_registered_rule_runs_in_reproduce_compare_and_table(toy_rule, tmp_path, capsys):
    assert main(["reproduce", "v_shape", "--method", toy_rule, "--method", "gmm", "--out", str(tmp_path / "r")]) == 0
    assert _methods(tmp_path / "r" / "reproduce.csv") == {toy_rule, "gmm"}
    assert main(["compare", "v_shape", "--method", toy_rule, "--seeds", "2", "--out", str(tmp_path / "c")]) == 0
    assert _methods(tmp_path / "c" / "compare.csv") == {toy_rule}
    assert main(["table", "--scenario", "v_shape", "--method", toy_rule, "--method", "calinon", "--seeds", "2",
                 "--workers", "1", "--grid", "3", "--sweep-step", "0.5", "--sweep-seeds", "2", "--no-perturbation",
                 "--no-progress", "--out", str(tmp_path / "t")]) == 0
    assert _methods(tmp_path / "t" / "runs.csv") == {toy_rule, "calinon"}
    with open(tmp_path / "t" / "sweep.csv", newline="") as f:  # --sweep-seeds 2: the table's own seeds only
        assert {r["seed"] for r in csv.DictReader(f)} == {"0", "1"}
    assert f"`{toy_rule}`" in (tmp_path / "t" / "REPORT.md").read_text()


def test_a_rule_whose_compiled_twin_does_not_compile_is_one_line(uncompilable_rule, tmp_path, capsys):
    assert main(["reproduce", "v_shape", "--method", uncompilable_rule, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert f"rule '{uncompilable_rule}': its compiled twin 'kernel_step' does not compile" in err
    assert "Unknown attribute 'no_such_field'" in err and 'conftest.py", line' in err  # the reason, and where


def test_an_unregistered_method_is_refused_in_one_line(capsys):
    with pytest.raises(SystemExit) as e:
        main(["reproduce", "v_shape", "--method", "toy_nearest"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'toy_nearest'" in err and err.count("\n") == 1
