"""The ``[sweep]`` boundary of decision accuracy: read from the shipped files, and bad values
give one line naming the file and the key."""

import numpy as np
import pytest

from hmmr_bullet import Scenario, ScenarioError
from hmmr_bullet.cli import main

SWEEP = """[sweep]
base = "unbiased"
axis = 0
from = 0.5
to = 3.5
step = 0.01
boundary = 2.0
margin = 0.1
low_type = "left"
high_type = "right"
window = [1.5, 2.5]
"""


def test_the_v_boundary_is_read_from_the_file(scenario_dir):
    sw = Scenario.load(scenario_dir / "v_shape.toml").sweep
    assert (sw.boundary, sw.margin, sw.low_type, sw.high_type, sw.window) == (2.0, 0.1, "left", "right", (1.5, 2.5))
    assert sw.decides and sw.counted == (1.5, 2.5)
    assert (sw.first, sw.last) == (0.5, 3.5)


@pytest.mark.parametrize("name", ["v_shape", "v_smooth", "trident", "lasa_multi_models_1"])
def test_every_scenario_with_starts_both_sides_has_a_boundary(scenario_dir, name):
    sc = Scenario.load(scenario_dir / f"{name}.toml")
    sw = sc.sweep
    assert sw.decides
    # the scenario's own biased starts on the line agree with the declared sides
    for s in sc.starts:
        if s.biased and s.expect in (sw.low_type, sw.high_type):
            v = s.point[sw.axis]
            assert (v < sw.boundary) == (s.expect == sw.low_type), s.name


def test_without_a_boundary_the_line_does_not_decide(tmp_path, scenario_dir):
    text = (scenario_dir / "v_shape.toml").read_text()
    plain = "\n".join(line for line in SWEEP.splitlines()
                      if not line.startswith(("boundary", "margin", "low_type", "high_type", "window"))) + "\n"
    path = tmp_path / "plain.toml"
    path.write_text(text.replace(SWEEP, plain))
    sw = Scenario.load(path).sweep
    assert not sw.decides and sw.counted == (0.5, 3.5)


BAD = [
    ("margin missing", ("margin = 0.1\n", ""), "[sweep] margin: needed with boundary"),
    ("boundary missing", ("boundary = 2.0\n", ""), "[sweep] boundary: needed with margin"),
    ("window alone", ("boundary = 2.0\nmargin = 0.1\nlow_type = \"left\"\nhigh_type = \"right\"\n", ""),
     "[sweep] window: needs a boundary"),
    ("unknown type", ('low_type = "left"', 'low_type = "up"'),
     "[sweep] low_type: 'up' is not a type (types: left, right)"),
    ("same types", ('high_type = "right"', 'high_type = "left"'), "[sweep] high_type: 'left' is low_type too"),
    ("boundary outside", ("boundary = 2.0", "boundary = 4.0"), "[sweep] boundary: 4 is not inside the line"),
    ("boundary nan", ("boundary = 2.0", "boundary = nan"), "[sweep] boundary: expected a number"),
    ("margin zero", ("margin = 0.1", "margin = 0.0"), "[sweep] margin: expected a number in (0, 2e+06], got 0.0"),
    ("margin negative", ("margin = 0.1", "margin = -0.1"), "[sweep] margin: expected a number in (0, 2e+06], got -0.1"),
    ("margin too wide", ("margin = 0.1", "margin = 0.6"), "[sweep] margin: 0.6 leaves no counted start"),
    ("window reversed", ("window = [1.5, 2.5]", "window = [2.5, 1.5]"), "[sweep] window: expected [a, b] with"),
    ("window off the line", ("window = [1.5, 2.5]", "window = [0.0, 2.5]"), "[sweep] window: expected [a, b] with"),
    ("window one number", ("window = [1.5, 2.5]", "window = [1.5]"), "[sweep] window: expected an array of 2"),
    ("window huge", ("window = [1.5, 2.5]", "window = [-1e300, 2.5]"), "[sweep] window: expected an array of 2"),
    ("type not a string", ('low_type = "left"', "low_type = 3"), "[sweep] low_type: expected a string"),
    # one start, not a line: it was swept, and its "switch point" reported
    ("step longer than the line", ("step = 0.01", "step = 5.0"), "[sweep] step: 5 is longer than the line from 0.5 to 3.5"),
    # 0.5, 1.3, 2.1, 2.9: no start on the left of the window; decision accuracy divided by 0
    ("step over a side", ("step = 0.01", "step = 0.8"), "[sweep] step: 0.8 puts no start of the line at x <= 1.9 "
                                                        "(the low side of the boundary 2, counted within 1.5..2.5)"),
    ("step over the window", ("step = 0.01", "step = 2.9"), "[sweep] step: 2.9 puts no start of the line at x <= 1.9"),
]


def test_a_line_never_goes_past_its_end(scenario_dir):
    """from 0.5 to 3.5 by 0.7 swept 4.0 too (numpy's arange past the end by up to half a step)."""
    import dataclasses

    sc = Scenario.load(scenario_dir / "v_shape.toml")
    plain = dataclasses.replace(sc.sweep, step=0.7, boundary=None, margin=None, low_type=None, high_type=None,
                                window=None)  # by 0.7 the window's right side gets no start
    values, pts = sc.replace(sweep=plain).sweep_starts()
    np.testing.assert_array_equal(values, [0.5, 1.2, 1.9, 2.6, 3.3])
    assert np.array_equal(pts[:, 0], values) and (pts[:, 1] == pts[0, 1]).all()
    assert len(sc.sweep_starts()[0]) == 301 and sc.sweep_starts()[0][-1] == 3.5  # a whole number of steps: both ends


@pytest.mark.parametrize("label, change, message", BAD, ids=[b[0] for b in BAD])
def test_bad_boundaries_give_one_line(tmp_path, scenario_dir, capsys, label, change, message):
    text = (scenario_dir / "v_shape.toml").read_text()
    assert SWEEP in text
    old, new = change
    assert old in SWEEP
    path = tmp_path / "broken.toml"
    path.write_text(text.replace(SWEEP, SWEEP.replace(old, new)))
    with pytest.raises(ScenarioError) as e:
        Scenario.load(path)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("broken.toml") and message in msg, msg
    assert main(["sweep", str(path), "--seeds", "1", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()
