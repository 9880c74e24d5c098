"""Every command's figure exists, is a PNG, and has the panels it should (one per method
where curves would pile up); progress bars show on a terminal and not in a pipe."""

from __future__ import annotations

import fcntl
import os
import pty
import re
import select
import struct
import subprocess
import sys
import termios

import pytest

from hmmr_bullet.cli import main
from hmmr_bullet.output.figures import panels_of

TWO = ["--method", "gmm", "--method", "hmmr"]


def test_reproduce_figure_has_two_panels_per_method(tmp_path):
    assert main(["reproduce", "v_shape", *TWO, "--out", str(tmp_path)]) == 0
    assert panels_of(tmp_path / "reproduce.png") == 2 * 2


def test_compare_figure_has_one_panel_per_start(tmp_path):
    assert main(["compare", "v_shape", *TWO, "--seeds", "2", "--no-progress", "--out", str(tmp_path)]) == 0
    assert panels_of(tmp_path / "compare.png") == 5  # v_shape has five start points


def test_sweep_figure_has_one_panel_per_method(tmp_path):
    assert main(["sweep", "v_shape", *TWO, "--seeds", "2", "--no-progress", "--out", str(tmp_path)]) == 0
    assert panels_of(tmp_path / "sweep.png") == 2


def test_sim_figure_has_two_panels_per_method(tmp_path):
    assert main(["sim", "v_shape", *TWO, "--kinematic", "--no-progress", "--out", str(tmp_path)]) == 0
    assert panels_of(tmp_path / "sim.png") == 2 * 2


def test_model_figure_has_two_panels_per_method(tmp_path):
    from hmmr_bullet import Scenario, TrajectoryModel

    d = Scenario.load("v_shape").demonstrations(0)
    model = TrajectoryModel(8, random_state=0).fit(d.positions, dt=d.dt, labels=d.labels).save(tmp_path / "m.npz")
    assert main(["reproduce", "--model", str(model), "--start", "2", "1", *TWO, "--out", str(tmp_path / "o")]) == 0
    assert panels_of(tmp_path / "o" / "trajectory.png") == 2 * 2


@pytest.mark.slow
def test_table_figures_have_their_panels(tables):
    res, out = tables[1]
    M = len(res.config.methods)
    assert panels_of(out / "figures" / "v_shape_decision_map.png") == M
    assert panels_of(out / "figures" / "v_shape_switch_point.png") == M
    assert panels_of(out / "figures" / "s_shape_reproduce.png") == 2 * M


def _run_on_a_terminal(argv: list[str]) -> str:
    """Run ``hmmr-bullet argv`` with stderr on a pseudo-terminal; what the terminal showed."""
    master, slave = pty.openpty()
    # a terminal of 100 x 30 characters (a fresh pty has 0 columns, and tqdm then draws nothing)
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))
    proc = subprocess.Popen([sys.executable, "-m", "hmmr_bullet", *argv], stdout=subprocess.DEVNULL, stderr=slave,
                            stdin=subprocess.DEVNULL)
    os.close(slave)
    shown = b""
    while True:
        ready, _, _ = select.select([master], [], [], 60)
        if not ready:
            break
        try:
            chunk = os.read(master, 4096)
        except OSError:  # the child closed the terminal
            break
        if not chunk:
            break
        shown += chunk
    proc.wait(timeout=60)
    os.close(master)
    assert proc.returncode == 0, shown
    return shown.decode(errors="replace")


def test_progress_bar_on_a_terminal_and_not_in_a_pipe(tmp_path):
    argv = ["compare", "v_shape", "--method", "gmm", "--seeds", "2", "--out", str(tmp_path)]
    shown = _run_on_a_terminal(argv)
    # the bar counts seeds; tqdm skips a redraw within 0.1 s of the last one, and the second
    # seed (no imports left to pay) can finish that fast, so 1/2 or 2/2 is what must show
    assert "compare v_shape" in shown and re.search(r"\b[12]/2\b", shown), shown
    piped = subprocess.run([sys.executable, "-m", "hmmr_bullet", *argv], capture_output=True, text=True)
    assert piped.returncode == 0 and piped.stderr == ""
    quiet = _run_on_a_terminal(argv + ["--no-progress"])
    assert "compare v_shape" not in quiet
