"""Two runs into one output folder: the second exits 2 at once, with one line naming the
folder and the first run's pid; after the first is killed (SIGKILL) the folder is free."""

from __future__ import annotations

import csv
import os
import signal
import subprocess
import sys

import pytest

from hmmr_bullet.cli import main
from hmmr_bullet.output.lock import LOCK_NAME, OutputLocks

# a real `hmmr-bullet reproduce` whose experiment blocks: it holds its folder's lock as a run does
RUNNING = """
import sys, time
import hmmr_bullet.cli.reproduce as r
from hmmr_bullet.cli import main

def blocked(*args, **kwargs):
    print("running", flush=True)
    time.sleep(600)  # until its fixture kills it

r.run_reproduce = blocked
main(["reproduce", "v_shape", "--out", sys.argv[1]])
"""

# (argv before --out, the function of the command's module that does the work)
COMMANDS = {
    "reproduce": (["reproduce", "v_shape"], "hmmr_bullet.cli.reproduce.run_reproduce"),
    "compare": (["compare", "v_shape", "--seeds", "2", "--no-progress"], "hmmr_bullet.cli.reproduce.run_compare"),
    "sweep": (["sweep", "v_shape", "--no-progress"], "hmmr_bullet.cli.reproduce.run_sweep"),
    "sim": (["sim", "v_shape", "--no-progress"], "hmmr_bullet.cli.sim.plan_sim"),
    "table": (["table", "--scenario", "v_shape", "--no-progress"], "hmmr_bullet.cli.table.run_jobs"),
}


@pytest.fixture
def running(tmp_path, spawned):
    """``running(folder)``: a reproduce run in another process, at work in ``folder`` (a Popen)."""
    return lambda folder: spawned(RUNNING, folder, "running", cwd=tmp_path)


def _not_called(*args, **kwargs):
    raise AssertionError("the command started its work in a folder another run holds")


@pytest.fixture(scope="module")
def held(tmp_path_factory, spawner):
    """``(folder, pid)``: a folder a reproduce run in another process is at work in, for every
    command below to try (none of them may write there)."""
    root = tmp_path_factory.mktemp("held")
    with spawner() as start:
        first = start(RUNNING, root / "out", "running", cwd=root)
        yield root / "out", first.pid


@pytest.mark.parametrize("name", COMMANDS)
def test_a_second_run_into_the_folder_exits_2_at_once(capsys, monkeypatch, held, name):
    out, pid = held
    argv, work = COMMANDS[name]
    monkeypatch.setattr(work, _not_called)
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"hmmr-bullet: error: {out}: ") and f"pid {pid}" in err
    assert os.listdir(out) == [LOCK_NAME]  # nothing written beside the first run's lock


def test_the_same_from_the_console_script(held):
    out, pid = held
    second = subprocess.run([sys.executable, "-m", "hmmr_bullet", "reproduce", "v_shape", "--out", str(out)],
                            capture_output=True, text=True, timeout=120)
    assert second.returncode == 2 and second.stderr.count("\n") == 1
    assert str(out) in second.stderr and f"pid {pid}" in second.stderr
    assert os.listdir(out) == [LOCK_NAME]


def test_after_kill_9_of_the_first_run_the_next_one_writes(tmp_path, capsys, running):
    out = tmp_path / "out"
    first = running(out)
    os.kill(first.pid, signal.SIGKILL)
    first.wait(timeout=10)
    assert main(["reproduce", "v_shape", "--method", "gmm", "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    rows = list(csv.DictReader((out / "reproduce.csv").open()))
    assert {r["method"] for r in rows} == {"gmm"}
    assert not (out / LOCK_NAME).exists()  # the killed run's lock file, taken over and removed


def test_runs_one_after_the_other_into_one_folder(tmp_path):
    out = tmp_path / "out"
    for _ in range(2):
        assert main(["reproduce", "v_shape", "--method", "gmm", "--out", str(out)]) == 0
    assert LOCK_NAME not in os.listdir(out)


def test_the_filesystem_root_is_no_output_folder(capsys, monkeypatch):
    monkeypatch.setattr("hmmr_bullet.cli.reproduce.run_reproduce", _not_called)  # nothing is written there
    assert main(["reproduce", "v_shape", "--method", "gmm", "--out", "/"]) == 2
    assert capsys.readouterr().err == "hmmr-bullet: error: --out /: the filesystem's root; give a folder of the run's own\n"


def test_refused_input_leaves_no_folder(tmp_path):
    out = tmp_path / "results" / "sweep"
    assert main(["sweep", "s_shape", "--no-progress", "--out", str(out)]) == 2  # s_shape has no [sweep]
    assert not (tmp_path / "results").exists()


def test_a_sim_writing_a_bag_another_run_writes_exits_2_at_once(tmp_path, capsys, monkeypatch):
    bag = tmp_path / "bag"
    monkeypatch.setattr("hmmr_bullet.cli.sim.plan_sim", _not_called)
    with OutputLocks() as other:  # another command's lock (a lock file is held per open file)
        other.hold_entry(bag, "--bag")
        assert main(["sim", "v_shape", "--no-progress", "--bag", str(bag), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"hmmr-bullet: error: {bag}: ") and f"pid {os.getpid()}" in err
    assert os.listdir(tmp_path) == []  # neither the bag nor the run's folder was started


def test_a_sim_on_another_arm_locks_its_own_folder_before_the_fit(tmp_path, capsys, monkeypatch):
    """``sim s_shape --robot panda`` writes results/s_shape-panda: a run in results/s_shape
    does not stop it, one in results/s_shape-panda does, before anything is fitted."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr("hmmr_bullet.cli.sim.plan_sim", _not_called)
    with OutputLocks() as other:
        other.hold(tmp_path / "results" / "s_shape")
        with pytest.raises(AssertionError, match="started its work"):  # not refused: it went on to plan
            main(["sim", "s_shape", "--robot", "panda", "--no-progress"])
        other.hold(tmp_path / "results" / "s_shape-panda")
        assert main(["sim", "s_shape", "--robot", "panda", "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"hmmr-bullet: error: results/s_shape-panda: another hmmr-bullet run (pid {os.getpid()})")
        # a flag that cannot go with the others is that flag's error, not the lock's
        assert main(["sim", "s_shape", "--robot", "panda", "--arm", "right", "--no-progress"]) == 2
        assert capsys.readouterr().err.startswith("hmmr-bullet: error: --arm right picks Baxter's side, and the arm "
                                                  "here is panda")


def test_a_command_removes_what_a_killed_run_left_staged_in_its_folder(tmp_path):
    out = tmp_path / "out"
    for left in (".sim-k1l2.tmp", ".old-x9.tmp"):  # a sim killed while its arm ran, or mid-swap
        (out / left).mkdir(parents=True)
        (out / left / "sim.png").write_bytes(b"stale")
    (out / "notes.tmp").write_text("mine")  # not a staged folder: kept
    assert main(["reproduce", "v_shape", "--method", "gmm", "--out", str(out)]) == 0
    assert sorted(os.listdir(out)) == ["notes.tmp", "reproduce.csv", "reproduce.json", "reproduce.png"]
