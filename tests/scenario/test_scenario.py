"""Scenario files: the shipped ones load; bad ones give one line naming file and key."""

import re
from dataclasses import replace
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

import numpy as np
import pytest

from hmmr_bullet import Scenario, ScenarioError
from hmmr_bullet.cli import main
from hmmr_bullet.scenario import shipped_scenarios

NAMES = tuple(p.stem for p in shipped_scenarios())
SYNTHETIC = tuple(n for n in NAMES if not n.startswith("lasa_"))  # recorded data: tests/test_lasa.py


def test_the_paper_scenarios_are_shipped():
    assert {"s_shape", "m_shape", "v_shape"} <= set(NAMES)


@pytest.mark.parametrize("name", SYNTHETIC)
def test_shipped_scenarios_load_and_synthesise(scenario_dir, name):
    sc = Scenario.load(scenario_dir / f"{name}.toml")
    d = sc.demonstrations()
    assert len(d.positions) == sc.demonstration.per_type * len(sc.types)
    assert all(x.shape == (sc.n_steps, sc.dim) for x in d.positions)
    assert d.dt == sc.tau
    assert any(not s.biased for s in sc.starts) and any(s.biased for s in sc.starts)
    again = sc.demonstrations()
    for a, b in zip(d.positions, again.positions):
        np.testing.assert_array_equal(a, b)
    other = sc.demonstrations(seed=sc.seed + 1)
    assert not np.allclose(d.positions[0], other.positions[0])


def test_noise_has_the_scenario_variance(scenario_dir):
    sc = Scenario.load(scenario_dir / "v_shape.toml")
    sc = sc.replace(demonstration=replace(sc.demonstration, per_type=200))
    d = sc.demonstrations(seed=3)
    res = np.concatenate([x - sc.expected(k) for x, k in zip(d.positions, d.labels)])
    assert res.var() == pytest.approx(0.5, rel=0.03)
    clean_v = [np.gradient(sc.expected(k), sc.tau, axis=0) for k in range(2)]
    res_v = np.concatenate([v - clean_v[k] for v, k in zip(d.velocities, d.labels)])
    assert res_v.var() == pytest.approx(0.5, rel=0.03)


@pytest.mark.parametrize("noise", ["iid_x", "smooth"])
def test_other_noise_models(scenario_dir, noise):
    sc = Scenario.load(scenario_dir / "v_shape.toml")
    sc = sc.replace(demonstration=replace(sc.demonstration, noise=noise, per_type=100))
    d = sc.demonstrations(seed=0)
    res = np.concatenate([x - sc.expected(k) for x, k in zip(d.positions, d.labels)])
    assert res.var() == pytest.approx(0.5, rel=0.15)
    if noise == "smooth":  # low-frequency: neighbouring samples are strongly correlated
        r = res[:-1, 0] @ res[1:, 0] / (res[:, 0] @ res[:, 0])
        assert r > 0.9


def test_paths_follow_the_design(scenario_dir):
    v = Scenario.load(scenario_dir / "v_shape.toml")
    np.testing.assert_allclose(v.expected(0)[[0, -1]], [[2, 1], [-1.5, 8]])
    m = Scenario.load(scenario_dir / "m_shape.toml")
    left, right = m.types
    np.testing.assert_allclose(left.at(np.array([1.0])), [[0.0, 0.0]], atol=1e-9)
    np.testing.assert_allclose(right.at(np.array([1.0])), [[4.0, 0.0]], atol=1e-9)
    # the shared stroke: same position and velocity on both types
    np.testing.assert_allclose(m.expected(0)[:25], m.expected(1)[:25], atol=1e-9)
    s = Scenario.load(scenario_dir / "s_shape.toml")
    plus, minus = s.expected(0), s.expected(1)
    np.testing.assert_allclose(plus[[0, -1]], minus[[0, -1]], atol=1e-9)
    mid_p = s.types[0].at(np.array([0.5]))
    mid_m = s.types[1].at(np.array([0.5]))
    np.testing.assert_allclose(mid_p, mid_m, atol=1e-9)  # they cross at s = 0.5
    vp = np.linalg.norm(np.gradient(plus, s.tau, axis=0), axis=1)
    vm = np.linalg.norm(np.gradient(minus, s.tau, axis=0), axis=1)
    assert np.abs(vp - vm).max() > 0.5  # different velocity profiles


BAD = [
    ("missing key", lambda t: t.replace("tau = 0.01", ""), "missing key [scenario] tau"),
    ("wrong type", lambda t: t.replace("n_steps = 120", 'n_steps = "120"'), "[scenario] n_steps: expected an integer"),
    ("nan", lambda t: t.replace("variance = 0.5", "variance = nan"), "[demonstrations] variance: expected a number in [0, 1e+06], got nan"),
    ("negative variance", lambda t: t.replace("variance = 0.5", "variance = -0.5"), "[demonstrations] variance"),
    ("one demonstration", lambda t: t.replace("per_type = 4", "per_type = 1"), "[demonstrations] per_type: expected an integer in [2, 1000], got 1"),
    ("T < states", lambda t: t.replace("n_steps = 120", "n_steps = 8"), "n_steps = 8 is smaller than [model] n_states = 10"),
    ("unknown key", lambda t: t.replace("n_states = 10", "n_states = 10\ncolour = 'red'"), "unknown key 'colour' in [model]"),
    ("bad start", lambda t: t.replace("point = [2.0, 1.0]", "point = [2.0, 1.0, 3.0]"), "point: expected 2 numbers"),
    ("unknown type", lambda t: t.replace('expect = "left"', 'expect = "up"', 1), "expect: 'up' is not a type"),
    ("not toml", lambda t: t.replace("[model]", "[model"), "not valid TOML"),
    ("inf point", lambda t: t.replace("[-1.5, 8.0]", "[-1.5, inf]"), "points: expected"),
    ("duplicate start", lambda t: t.replace('name = "left_mild"', 'name = "unbiased"'), "start names must be unique"),
]


@pytest.mark.parametrize("label, edit, message", BAD, ids=[b[0] for b in BAD])
def test_bad_scenario_files_give_one_line(tmp_path, scenario_dir, capsys, label, edit, message):
    text = (scenario_dir / "v_shape.toml").read_text()
    bad = edit(text)
    assert bad != text
    path = tmp_path / "broken.toml"
    path.write_text(bad)
    with pytest.raises(ScenarioError) as e:
        Scenario.load(path)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("broken.toml") and message in msg
    assert main(["reproduce", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_a_file_saved_by_a_windows_editor_loads_as_the_original(scenario_dir, tmp_path):
    """A byte-order mark and CRLF line ends: the same scenario."""
    text = (scenario_dir / "v_shape.toml").read_text()
    (tmp_path / "v_shape.toml").write_bytes(("\ufeff" + text.replace("\n", "\r\n")).encode("utf-8"))
    a, b = Scenario.load(scenario_dir / "v_shape.toml"), Scenario.load(tmp_path / "v_shape.toml")
    assert b.raw == a.raw


def test_a_local_file_read_for_a_shipped_scenario_s_name_is_said(tmp_path, monkeypatch, capsys):
    """./scenarios/v_shape.toml is read for "v_shape" (the lookup's order): the command says
    so, since the shipped v_shape was meant as often as not. In the checkout the two are one file."""
    from hmmr_bullet.scenario import shadowing

    shipped = next(p for p in shipped_scenarios() if p.stem == "v_shape")
    monkeypatch.chdir(shipped.parent.parent)
    assert shadowing("v_shape") is None
    monkeypatch.chdir(tmp_path)
    (tmp_path / "scenarios").mkdir()
    (tmp_path / "scenarios" / "v_shape.toml").write_text(shipped.read_text().replace("\nseed = 0", "\nseed = 7"))
    assert shadowing("v_shape") == shadowing("v_shape.toml") == Path("scenarios/v_shape.toml")
    assert shadowing("m_shape") is None and shadowing("scenarios/v_shape.toml") is None
    assert main(["reproduce", "v_shape", "--method", "gmm", "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    assert out.startswith("note: read scenarios/v_shape.toml (in this folder), not the shipped v_shape\n")
    assert "v_shape: seed 7," in out


def test_a_shipped_scenario_loads_by_its_file_name_too(tmp_path, monkeypatch):
    """``v_shape`` and ``v_shape.toml`` name the same shipped file where no such file is in
    the working folder, so a scenario's ``source`` loads it again; a path is only a path."""
    monkeypatch.chdir(tmp_path)
    sc = Scenario.load("v_shape.toml")
    assert sc.source == "v_shape.toml" and Scenario.load(sc.source).raw == Scenario.load("v_shape").raw
    with pytest.raises(ScenarioError, match=r"^nope\.toml: no such scenario \(available: .*v_shape"):
        Scenario.load("nope.toml")
    with pytest.raises(ScenarioError, match=r"sub/v_shape\.toml: scenario file not found"):
        Scenario.load("sub/v_shape.toml")
    # a folder in the name makes it a path: the shipped v_shape ran for a missing ../v_shape
    for missing in ("sub/v_shape", "../v_shape", "./v_shape", "./v_shape.toml", str(tmp_path / "nothere" / "v_shape")):
        with pytest.raises(ScenarioError, match=rf"^{re.escape(missing)}: scenario file not found$"):
            Scenario.load(missing)
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "mine.toml").write_text(next(p for p in shipped_scenarios() if p.stem == "v_shape").read_text())
    assert Scenario.load("sub/mine").raw == Scenario.load("v_shape").raw  # a path without its .toml
    for empty in ("", "  "):
        with pytest.raises(ScenarioError, match=r"^scenario: an empty name; give a scenario's name"):
            Scenario.load(empty)
    (tmp_path / "v_shape.toml").write_text("[scenario]\n")  # a file here is the file meant
    with pytest.raises(ScenarioError, match=r"^v_shape\.toml: missing key"):
        Scenario.load("v_shape.toml")


def test_missing_file_and_unknown_method_from_the_cli(tmp_path, capsys, monkeypatch):
    """One line and exit 2 for each; the console script passes main's code on
    (tests/cli/test_cli.py::test_the_console_script_exits_with_main_s_code_and_loses_no_output)."""
    from hmmr_bullet.cli import main

    monkeypatch.chdir(tmp_path)

    def run(*args):
        try:
            code = main(list(args))
        except SystemExit as e:  # argparse's own errors
            code = e.code
        return code, capsys.readouterr().err

    code, err = run("reproduce", str(tmp_path / "nope.toml"))
    assert code == 2 and err.count("\n") == 1 and "scenario file not found" in err
    code, err = run("reproduce", "v_shape", "--method", "viterbi")
    assert code == 2 and err.count("\n") == 1 and "invalid choice: 'viterbi'" in err
    code, err = run("reproduce", "no_such_scenario")
    assert code == 2 and err.count("\n") == 1 and "no such scenario" in err and "v_shape" in err


@pytest.mark.parametrize("end", ["ramp", "rest"])
def test_the_end_profile_comes_to_rest_on_the_goal(scenario_dir, end):
    text = (scenario_dir / "v_shape.toml").read_text().replace('end = "ramp"', f'end = "{end}"')
    sc = Scenario.from_dict(tomllib.loads(text), source="v.toml")
    T = sc.n_steps
    x = sc.expected(0)
    v = np.gradient(x, sc.tau, axis=0)
    speed = np.linalg.norm(v, axis=1)
    np.testing.assert_allclose(x[-1], [-1.5, 8.0], atol=1e-12)  # on the goal
    rest = int(np.floor((T - 1) * (1 - 1 / 6)))  # the last sixth of the time at rest
    assert np.all(speed[rest + 2:] == 0.0)
    if end == "ramp":
        # velocity continuous: no step changes the speed by more than the ramp's slope allows
        # (a plain stop drops from full speed to zero in one step)
        assert np.abs(np.diff(speed[:rest + 2])).max() < 0.1 * speed.max()
        u = np.linspace(0, 1, 100_001)
        r = sc.types[0].progress(u)
        dr = np.diff(r) / np.diff(u)
        assert np.abs(np.diff(dr)).max() < 1e-3  # dr/du continuous to the grid's resolution
        assert dr[-1] == 0.0 and r[-1] == pytest.approx(1.0, abs=1e-12)
    else:
        assert np.abs(np.diff(speed)).max() > 0.5 * speed.max()


def test_end_none_keeps_the_old_constant_speed(scenario_dir):
    text = (scenario_dir / "v_shape.toml").read_text().replace('end = "ramp"', 'end = "none"')
    sc = Scenario.from_dict(tomllib.loads(text), source="v.toml")
    speed = np.linalg.norm(np.gradient(sc.expected(0), sc.tau, axis=0), axis=1)
    np.testing.assert_allclose(speed, speed[0], rtol=1e-9)  # moving to the last step
    assert sc.scoring.rest_speed is None  # nothing ends at rest: the final speed is not checked


def test_bad_end_profile_is_one_line(scenario_dir):
    text = (scenario_dir / "v_shape.toml").read_text().replace('end = "ramp"', 'end = "stop"', 1)
    with pytest.raises(ScenarioError, match=r"\[\[types\]\] #1 timing\.end: expected one of 'none', 'rest', 'ramp'"):
        Scenario.from_dict(tomllib.loads(text), source="v.toml")


# -- [model] and [reproduction]: the rows of hmmr_bullet.core.params ----------------------
def test_model_and_reproduction_keys_are_the_parameter_tables():
    from dataclasses import fields

    from hmmr_bullet.core.params import MODEL_PARAMS, ROLLOUT_PARAMS
    from hmmr_bullet.scenario.config import SCHEMA, ModelConfig, ReproductionConfig
    for table, params, left_out, config in (("model", MODEL_PARAMS, "random_state", ModelConfig),
                                            ("reproduction", ROLLOUT_PARAMS, "tau", ReproductionConfig)):
        keys = SCHEMA[table].fields
        rows = [p for p in params if p.name != left_out]
        assert list(keys) == [p.name for p in rows] == [f.name for f in fields(config)]
        for p in rows:
            f = keys[p.name]
            assert (f.kind, f.high, f.strict_low, f.choices) == (p.kind, p.high, p.strict_low, p.choices), p.name
            # the two documented differences: a scenario names its n_states, and reproduces 2 steps at least
            assert f.low == (2 if p.name == "n_steps" else p.low), p.name
            assert f.required == (p.name == "n_states") and (f.required or f.default == p.default), p.name


def _v_shape(scenario_dir, edit) -> dict:
    text = (scenario_dir / "v_shape.toml").read_text()
    new = edit(text)
    assert new != text
    return tomllib.loads(new)


@pytest.mark.parametrize("old, new, message", [
    ("n_states = 10", "n_states = 0", "broken.toml: [model] n_states: expected an integer in [1, 500], got 0"),
    # quoted as the file spells it, not as Python prints it
    ("n_states = 10", "n_states = true", "broken.toml: [model] n_states: expected an integer in [1, 500], got true"),
    ("n_states = 10", "n_states = [false, 2]", "[model] n_states: expected an integer in [1, 500], got [false, 2]"),
    ("n_states = 10", "", "broken.toml: missing key [model] n_states (an integer in [1, 500])"),
    ("n_states = 10", "n_states = 10\ntol = 0.0", "[model] tol: expected a number in (0, 1e+06], got 0.0"),
    ('gain = "adaptive"', 'gain = "stiff"', "[reproduction] gain: expected one of 'adaptive', 'constant', got 'stiff'"),
    ('gain = "adaptive"', 'gain = "adaptive"\nbcf_gamma = 0.0', "[reproduction] bcf_gamma: expected a number in (0, 1]"),
    ('gain = "adaptive"', 'gain = "adaptive"\nn_steps = 1', "[reproduction] n_steps: expected an integer in [2, 5000]"),
    ('gain = "adaptive"', 'gain = "adaptive"\ntau = 0.01', "unknown key 'tau' in [reproduction]"),
    ("n_states = 10", "n_states = 10\nrandom_state = 3", "unknown key 'random_state' in [model]"),
    ("seed = 0", "seed = 99999999999999999999", "broken.toml: [scenario] seed: expected an integer in [0, 4294967295], "
                                                "got 99999999999999999999"),
    ("kp_min = 50.0", "kp_min = 300.0", "broken.toml: [reproduction] kp_min = 300.0 exceeds kp_max = 200.0"),
    ("kp_max = 200.0", "kp_max = 30000.0", "broken.toml: [scenario] tau, [reproduction] unstable gains: tau^2 * K^P = "
                                           "3 >= 2 (tau = 0.01, K^P up to 30000.0)"),
])
def test_bad_model_and_reproduction_keys(scenario_dir, old, new, message):
    data = _v_shape(scenario_dir, lambda t: t.replace(old, new))
    with pytest.raises(ScenarioError) as e:
        Scenario.from_dict(data, source="broken.toml")
    assert message in str(e.value)


def test_a_one_state_scenario_loads_and_defaults_are_the_tables(scenario_dir):
    from hmmr_bullet.core.params import MODEL_PARAMS, ROLLOUT_PARAMS, defaults
    sc = Scenario.from_dict(_v_shape(scenario_dir, lambda t: t.replace("n_states = 10", "n_states = 1")),
                            source="one.toml")
    assert sc.model.n_states == 1
    table = {k: v for k, v in defaults(MODEL_PARAMS).items() if k != "random_state"}
    assert sc.model.estimator_params() == {**table, "n_states": 1}
    bare = _v_shape(scenario_dir, lambda t: t[:t.index("[reproduction]")] + t[t.index("[[starts]]"):])
    assert "reproduction" not in bare
    rep = Scenario.from_dict(bare, source="bare.toml").reproduction
    assert rep.rollout_options() == {k: v for k, v in defaults(ROLLOUT_PARAMS).items() if k not in ("n_steps", "tau")}


def test_replace_validates_as_a_file_does_and_results_record_what_ran(scenario_dir):
    """A change goes through the file's rules, and into ``raw``, which results JSON record
    (before, ``n_steps=1`` gave NaN paths and the JSON named the file's ``n_states``)."""
    import dataclasses

    from hmmr_bullet.output.files import header

    sc = Scenario.load(scenario_dir / "v_shape.toml")
    eight = sc.replace(model=dataclasses.replace(sc.model, n_states=8), tau=0.02)
    assert eight.model.n_states == 8 and eight.tau == 0.02 and eight.source == sc.source
    assert header(eight, ["hmmr"])["scenario"]["model"]["n_states"] == 8
    assert header(eight, ["hmmr"])["scenario"]["scenario"]["tau"] == 0.02
    assert sc.raw["model"]["n_states"] == 10  # the original is untouched
    # the same values give the same scenario, for every shipped one
    for path in shipped_scenarios():
        a = Scenario.load(path)
        b = a.replace(**{k: getattr(a, k) for k in ("model", "reproduction", "scoring", "robot", "experiments",
                                                      "sweep", "demonstration", "pushes", "tau")})
        assert (b.model, b.reproduction, b.scoring, b.robot, b.sweep, b.demonstration, b.pushes) == \
            (a.model, a.reproduction, a.scoring, a.robot, a.sweep, a.demonstration, a.pushes), path.name
    for change, message in ((dict(n_steps=1), r"^replace: v_shape\.toml: \[scenario\] n_steps: expected an integer in \[2, 5000\], got 1$"),
                            (dict(tau=-1.0), r"^replace: v_shape\.toml: \[scenario\] tau: expected a number"),
                            (dict(model=dataclasses.replace(sc.model, n_states=-1)), r"\[model\] n_states"),
                            (dict(demonstration=dataclasses.replace(sc.demonstration, smooth_harmonics=3)),
                             "smooth_harmonics: used only when"),
                            (dict(types=[]), r"^replace: 'types' cannot be changed")):
        with pytest.raises(ScenarioError, match=message):
            sc.replace(**change)


def test_a_bad_seed_or_type_name_is_one_line(scenario_dir):
    """The seed has a model's random_state bounds; a type name that is not one names the types
    (both were raw numpy and tuple errors)."""
    from hmmr_bullet import DataError

    sc = Scenario.load(scenario_dir / "v_shape.toml")
    for seed in (-1, 1.5, "a", True, 2**32):
        with pytest.raises(DataError, match=r"^seed must be None or an integer in \[0, 4294967295\], got "):
            sc.demonstrations(seed=seed)
    with pytest.raises(ScenarioError, match=r"^v_shape\.toml: no type 'up' \(types: left, right\)$"):
        sc.type_index("up")
    assert sc.type_index("right") == 1
    np.testing.assert_array_equal(sc.demonstrations(seed=np.int64(3)).positions[0], sc.demonstrations(3).positions[0])


def test_a_plane_in_a_3d_scenario_is_refused_not_ignored(scenario_dir, tmp_path):
    text = (scenario_dir / "s_shape.toml").read_text()
    assert "plane" not in text
    path = tmp_path / "s.toml"
    path.write_text(text.replace('model = "baxter"', 'model = "baxter"\nplane = "xy"', 1))
    with pytest.raises(ScenarioError, match=r"^s\.toml: \[robot\] plane: used only by 2-D scenarios \(a 3-D path "
                                            r"keeps its three axes\), here dim = 3 \(remove the key\)$"):
        Scenario.load(path)


def test_the_scenario_api_refuses_what_is_not_its_own_in_one_line(scenario_dir):
    """replace() with a dict for a config, ints for starts or pushes, load(None), expected(99):
    raw TypeErrors, AttributeErrors and IndexErrors; expected(-1) gave the last type."""
    sc = Scenario.load(scenario_dir / "v_shape.toml")
    for change, words in (({"model": {"n_states": 3}}, r"model: expected a ModelConfig, got \{'n_states': 3\}"),
                          ({"starts": [1, 2]}, r"starts: expected a list of Start, got \[1, 2\]"),
                          ({"pushes": [1]}, r"pushes: expected a list of Push, got \[1\]")):
        with pytest.raises(ScenarioError, match=rf"^replace: {words}$"):
            sc.replace(**change)
    assert sc.replace(n_steps=np.int64(100)).n_steps == 100  # numpy's integers are integers
    for path in (None, 3):
        with pytest.raises(ScenarioError, match=r"^Scenario\.load: expected a path or a scenario's name, got "):
            Scenario.load(path)
    for k in (99, -1, True, 0.5):
        with pytest.raises(ScenarioError, match=r"^v_shape\.toml: no type .* \(types 0-1: left, right\)$"):
            sc.expected(k)
    with pytest.raises(ScenarioError, match=r"^v_shape\.toml: n_steps must be None or an integer in \[1, 5000\], got -3$"):
        sc.expected(0, -3)
    assert sc.expected(np.int64(1), 5).shape == (5, 2)


def test_a_scenario_file_from_the_home_folder_loads(scenario_dir, tmp_path, monkeypatch):
    (tmp_path / "mine.toml").write_text((scenario_dir / "v_shape.toml").read_text())
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.chdir(tmp_path.parent)
    assert Scenario.load("~/mine.toml").source == "mine.toml"
    assert Scenario.load("~/mine").source == "mine.toml"  # a path's .toml may be left out, as without ~
    from hmmr_bullet.experiments.table import TableConfig, load_scenarios

    assert [sc.source for sc in load_scenarios(TableConfig(scenarios=("~/mine.toml",)))[1]] == ["mine.toml"]
