"""Interrupting `hmmr-bullet table`: SIGTERM (as Ctrl-C) or SIGKILL to the parent leaves no
worker alive, and the result folder keeps the last complete set, never a mix."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

TABLE = [sys.executable, "-m", "hmmr_bullet", "table", "--scenario", "v_shape", "--grid", "0", "--sim", "off",
         "--workers", "2", "--no-progress"]


def _children(pid: int) -> set[int]:
    out = set()
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                status = (entry / "status").read_text()
            except OSError:
                continue
            ppid = next((int(line.split()[1]) for line in status.splitlines() if line.startswith("PPid:")), None)
            if ppid == pid:
                out.add(int(entry.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = next(line for line in Path(f"/proc/{pid}/status").read_text().splitlines()
                     if line.startswith("State:"))
    except (OSError, StopIteration):
        return False
    return " Z " not in state and "zombie" not in state


def _wait_gone(pids: set[int], timeout: float = 10.0) -> set[int]:
    end = time.time() + timeout
    while time.time() < end:
        left = {p for p in pids if _alive(p)}
        if not left:
            return left
        time.sleep(0.1)
    return {p for p in pids if _alive(p)}


#: CPU seconds a worker has used when it is surely inside a job (they start forked, ready to work)
BUSY = 0.3


def _cpu_seconds(pid: int) -> float:
    """User and system CPU time the process ``pid`` has used (0 once it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime, stime


def _start_and_wait_for_workers(out: Path) -> tuple[subprocess.Popen, set[int]]:
    # more jobs than the workers can finish before the signal, however fast they start (they
    # are forked ready to work); the run is interrupted, so the rest never costs anything.
    # A process group of its own, as a shell gives a command: Ctrl-C signals the whole group
    proc = subprocess.Popen(TABLE + ["--seed", "100", "--seeds", "40", "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    workers: set[int] = set()
    end = time.time() + 60
    while time.time() < end and len(workers) < 2:
        workers |= _children(proc.pid)
        time.sleep(0.1)
    workers |= _children(proc.pid)
    # the signal must find the workers inside a job: wait until each has done some of its work
    while time.time() < end and min((_cpu_seconds(w) for w in workers), default=0.0) < BUSY:
        time.sleep(0.05)
    assert proc.poll() is None, "the table finished before it could be interrupted"
    assert min(_cpu_seconds(w) for w in workers) >= BUSY, "a worker never started a job"
    return proc, workers


@pytest.fixture(scope="module")
def first_set(tmp_path_factory):
    from hmmr_bullet.cli import main

    out = tmp_path_factory.mktemp("table")
    # any complete set will do: one method keeps it short, and this process has the imports
    assert main(TABLE[3:] + ["--method", "hmmr", "--seeds", "2", "--sweep-seeds", "2", "--out", str(out)]) == 0
    assert (out / "REPORT.md").exists()
    return out


def _snapshot(out: Path) -> dict[str, bytes]:
    return {p.relative_to(out).as_posix(): p.read_bytes() for p in out.rglob("*") if p.is_file()}


@pytest.mark.parametrize("how", ["SIGTERM to the parent", "Ctrl-C to the process group"])
def test_an_interruption_stops_the_workers_and_keeps_the_last_complete_set(first_set, how):
    """Ctrl-C at a terminal reaches the workers too: they leave it to the parent, and the
    terminal shows one line, not a worker's traceback."""
    before = _snapshot(first_set)
    proc, workers = _start_and_wait_for_workers(first_set)
    assert workers, "no worker process was seen"
    if how.startswith("SIGTERM"):
        proc.send_signal(signal.SIGTERM)
    else:
        os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and err == "hmmr-bullet: interrupted\n", err
    assert not _wait_gone(workers), "workers outlived their parent"
    assert _snapshot(first_set) == before  # the old set, whole; nothing of the new run
    assert not [p for p in first_set.iterdir() if p.name.startswith(".table-")]


def test_sigkill_of_the_parent_takes_the_workers_down(tmp_path):
    """What a killed run cannot remove it leaves in its output folder, hidden, where the next
    run into the folder removes it (never in the system's temporary folder, for good)."""
    from hmmr_bullet.cli import main
    from hmmr_bullet.output.files import STAGE_GLOB

    out = tmp_path / "out"
    proc, workers = _start_and_wait_for_workers(out)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    assert not _wait_gone(workers), "workers outlived a killed parent"
    assert not (out / "REPORT.md").exists()  # an unfinished run presents nothing
    left = sorted(p.name for p in out.glob(STAGE_GLOB))
    assert [n.split("-")[0] for n in left] == [".figures"], left  # the first seeds' figures, staged
    one = TABLE.index("--workers")  # the flag once, with 1 worker
    assert main([*TABLE[3:one], *TABLE[one + 2:], "--method", "hmmr", "--seeds", "1", "--sweep-seeds", "1",
                 "--workers", "1", "--out", str(out)]) == 0
    assert not list(out.glob(STAGE_GLOB)) and (out / "REPORT.md").exists()
