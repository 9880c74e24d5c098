"""Tables and arrays nested beyond one bound (limits.MAX_NESTING) are refused with one line."""

import pytest

from hmmr_bullet import Scenario, ScenarioError
from hmmr_bullet.cli import main
from hmmr_bullet.limits import MAX_NESTING, MAX_SCENARIO_BYTES

# each builds a file whose deepest value sits inside n tables or arrays (the file's own
# top-level table not counted)
SHAPES = {
    "dotted key": lambda n: "a" + ".b" * (n - 1) + " = 1\n",
    "table header": lambda n: "[a" + ".b" * (n - 1) + "]\nx = 1\n",
    "inline table": lambda n: "a = " + "{ b = " * n + "1" + " }" * n + "\n",
    "array": lambda n: "a = " + "[" * n + "1" + "]" * n + "\n",
    "array of tables": lambda n: "[[a" + ".b" * (n - 2) + "]]\nx = 1\n",  # the last b: an array of one table
}


def _load_message(tmp_path, text: str) -> str:
    path = tmp_path / "deep.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as e:
        Scenario.load(path)
    return str(e.value)


@pytest.mark.parametrize("shape", SHAPES)
def test_one_level_past_the_bound_is_refused_and_the_bound_itself_is_not(tmp_path, shape):
    build = SHAPES[shape]
    msg = _load_message(tmp_path, build(MAX_NESTING + 1))
    assert msg.startswith("deep.toml: ") and "\n" not in msg
    assert "nested too deeply" in msg and f"at most {MAX_NESTING} levels" in msg
    # at the bound the file gets as far as the schema, which knows no key 'a'
    msg = _load_message(tmp_path, build(MAX_NESTING))
    assert "nested too deeply" not in msg and "unknown key 'a'" in msg


@pytest.mark.parametrize("shape, n", [("dotted key", 400_000), ("table header", 400_000),
                                      ("inline table", 5_000), ("array", 5_000)])
def test_far_too_deep_is_one_line_from_the_cli(tmp_path, capsys, shape, n):
    text = SHAPES[shape](n)
    assert len(text) < MAX_SCENARIO_BYTES  # refused for its depth, not its size
    path = tmp_path / "deep.toml"
    path.write_text(text)
    assert main(["reproduce", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nested too deeply" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_the_message_names_the_start_of_the_path_or_the_line(tmp_path):
    msg = _load_message(tmp_path, "[model]\nsub = " + "{ x = " * 40 + "1" + " }" * 40 + "\n")
    assert msg.startswith("deep.toml: model.sub.x.x... (") and "keys deep" in msg
    # a long dotted key is refused before it is parsed (the parser's time grows with its square)
    msg = _load_message(tmp_path, "# a comment\n[model]\nn_states = 3\n" + "a" + ".b" * 100_000 + " = 1\n")
    assert msg.startswith("deep.toml: line 4: a dotted key of more than") and "nested too deeply" in msg


def test_from_dict_refuses_a_deep_dict_without_recursing():
    d: dict = {}
    inner = d
    for _ in range(100_000):  # far past the recursion limit of any recursive walk
        inner["b"] = {}
        inner = inner["b"]
    with pytest.raises(ScenarioError, match="nested too deeply"):
        Scenario.from_dict({"scenario": d}, source="made.toml")
