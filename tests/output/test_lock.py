"""hmmr_bullet.output.lock: one run per output folder, released when the run ends or dies."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest

from hmmr_bullet.errors import OutputError
from hmmr_bullet.output.lock import LOCK_NAME, OutputLocks

HOLDER = """
import sys, time
from hmmr_bullet.output.lock import OutputLocks
with OutputLocks() as locks:
    locks.hold(sys.argv[1])
    print("locked", flush=True)
    time.sleep(120)
"""


@pytest.fixture
def holder(spawned):
    """``holder(folder)``: another process holding ``folder``'s lock (a Popen; killed at the end)."""
    return lambda folder: spawned(HOLDER, folder, "locked")


def test_a_second_holder_is_refused_naming_the_folder_and_the_pid(tmp_path, holder):
    out = tmp_path / "out"
    first = holder(out)
    with OutputLocks() as locks, pytest.raises(OutputError) as e:
        locks.hold(out)
    msg = str(e.value)
    assert msg.startswith(f"{out}: ") and f"(pid {first.pid})" in msg and "\n" not in msg
    assert (out / LOCK_NAME).read_text() == f"{first.pid}\n"  # the refused one changed nothing


def test_after_kill_9_the_folder_is_free_and_the_stale_file_taken_over(tmp_path, holder):
    out = tmp_path / "out"
    first = holder(out)
    os.kill(first.pid, signal.SIGKILL)
    first.wait(timeout=10)
    assert (out / LOCK_NAME).read_text() == f"{first.pid}\n"  # left behind, but nobody holds it
    with OutputLocks() as locks:
        locks.hold(out)
        assert (out / LOCK_NAME).read_text() == f"{os.getpid()}\n"
    assert not (out / LOCK_NAME).exists()


def test_released_at_the_end_of_the_block_and_nothing_left_behind(tmp_path):
    out = tmp_path / "a" / "b"
    with OutputLocks() as locks:
        assert locks.hold(out) == out
        assert locks.hold(out) == out  # held already: nothing more
        assert (out / LOCK_NAME).read_text() == f"{os.getpid()}\n"
        with OutputLocks() as other, pytest.raises(OutputError, match=f"pid {os.getpid()}"):
            other.hold(out)  # another command of this same process is refused too
    assert not (tmp_path / "a").exists()  # created by the lock, still empty: removed
    with OutputLocks() as locks:
        locks.hold(out)
        (out / "result.csv").write_text("x\n")
    assert sorted(p.name for p in out.iterdir()) == ["result.csv"]  # the run's files stay, the lock file goes
    with OutputLocks() as locks:  # and the next run takes it again
        locks.hold(out)


FORKING_HOLDER = """
import os, sys, time
from hmmr_bullet.output.lock import OutputLocks
with OutputLocks() as locks:
    locks.hold(sys.argv[1])
    ready_r, ready_w = os.pipe()
    child = os.fork()
    if child == 0:  # a worker that outlives its killed parent for a while
        os.write(ready_w, b"1")  # it runs: the fork's hooks have closed its copy of the lock file
        time.sleep(60)
        os._exit(0)
    os.read(ready_r, 1)  # on a busy machine the parent could be killed before the child ever ran
    print(child, flush=True)
    time.sleep(120)
"""


def test_a_forked_worker_does_not_keep_the_folder_locked(tmp_path):
    out = tmp_path / "out"
    parent = subprocess.Popen([sys.executable, "-c", FORKING_HOLDER, str(out)], stdout=subprocess.PIPE, text=True)
    child = int(parent.stdout.readline())
    try:
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(timeout=10)
        os.kill(child, 0)  # the worker is still alive (this raises if not)
        assert (out / LOCK_NAME).exists()  # the killed parent could not remove it
        with OutputLocks() as locks:
            locks.hold(out)
    finally:
        try:
            os.kill(child, signal.SIGKILL)
        except ProcessLookupError:
            pass


@pytest.mark.parametrize("where", ["a file", "under a file"])
def test_a_folder_that_cannot_be_made_is_one_line(tmp_path, where):
    f = tmp_path / "f"
    f.write_text("x")
    folder = f if where == "a file" else f / "out"
    with OutputLocks() as locks, pytest.raises(OutputError, match="cannot write"):
        locks.hold(folder)
    assert f.read_text() == "x"


def test_what_stands_where_the_lock_file_goes_is_named(tmp_path, fifo):
    """A folder there was "out: cannot write (Is a directory)", a pipe "(Invalid argument)":
    neither named the lock file to remove."""
    (tmp_path / "a" / LOCK_NAME).mkdir(parents=True)
    fifo(f"b/{LOCK_NAME}")
    (tmp_path / "c").mkdir()
    (tmp_path / "c" / LOCK_NAME).symlink_to(tmp_path / "nowhere")
    for folder, kind in (("a", "a folder"), ("b", r"a named pipe \(FIFO\)"), ("c", "a link to nothing")):
        with OutputLocks() as locks, pytest.raises(OutputError, match=rf"^{tmp_path / folder / LOCK_NAME}: {kind}, where "
                                                                      rf"hmmr-bullet keeps the lock of .*{folder}; remove it$"):
            locks.hold(tmp_path / folder)
    assert not (tmp_path / "nowhere").exists()


def test_an_entry_is_locked_by_a_file_beside_it_and_released(tmp_path):
    bag = tmp_path / "bags" / "run1"
    beside = tmp_path / "bags" / f".run1{LOCK_NAME}"
    with OutputLocks() as locks:
        assert locks.hold_entry(bag, "--bag") == bag
        assert locks.hold_entry(bag, "--bag") == bag  # held already: nothing more
        assert beside.read_text() == f"{os.getpid()}\n" and not bag.exists()  # the bag folder stays the run's
        with OutputLocks() as other, pytest.raises(OutputError) as e:
            other.hold_entry(bag, "--bag")
        msg = str(e.value)
        assert msg.startswith(f"{bag}: ") and f"(pid {os.getpid()})" in msg and msg.endswith("give another --bag")
        with OutputLocks() as other:  # its folder, and another entry in it, are other outputs
            other.hold(bag.parent)
            other.hold_entry(bag.parent / "run2", "--bag")
    assert not (tmp_path / "bags").exists()  # created by the lock, still empty: removed
