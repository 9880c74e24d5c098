"""The scripts in examples/ run as a user would run them (so they never rot)."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


@pytest.mark.parametrize("script, args, expect", [
    ("python_api.py", [], "types followed from x = 1.6 / 2.0 / 2.4: left"),
    ("compare_methods.py", ["s_shape", "2"], "s_shape, 2 seeds"),
    ("decision_map.py", ["map.png"], "wrote map.png"),
    ("fit_your_demos.py", ["demo_out"], "JointTrajectory for panda_joint1"),
    ("your_data_check.py", ["check_out"], "paths bounded; type followed"),  # "all N paths bounded" only
    ("control_loop.py", [], "start [2.3, 1.0]: followed right"),
])
def test_example_runs(tmp_path, script, args, expect):
    done = subprocess.run([sys.executable, str(EXAMPLES / script), *args], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert expect in done.stdout
    assert "Traceback" not in done.stderr


def test_every_example_is_tested():
    tested = {"python_api.py", "compare_methods.py", "decision_map.py", "fit_your_demos.py", "your_data_check.py",
              "control_loop.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested
