"""hmmr_bullet.output.runs: the staged set of a sim run (:class:`SimSet`)."""

from __future__ import annotations

import time
import types
from pathlib import Path

import pytest

from hmmr_bullet.atomic import atomic_write
from hmmr_bullet.output import figures
from hmmr_bullet.output.figure_pool import FigurePool
from hmmr_bullet.output.runs import SimSet

DRAW_S = 1.0  # how long the stand-in figure takes, in the forked figure process


def _slow_figure(marker, path):
    Path(marker).write_text("")  # the figure process has begun this figure
    time.sleep(DRAW_S)
    return atomic_write(path, b"png")  # as every figure writes: it makes the folder if it is gone


@pytest.mark.parametrize("ending", ["an error", "no write"])
def test_a_set_left_before_its_write_stops_the_figures_it_started(tmp_path, monkeypatch, ending):
    """Leaving a set's block without :meth:`SimSet.write` (an error, or a caller that stops)
    stops the figure process before the staged folder goes: the figure it was drawing does
    not bring the folder back (the pool is the caller's, still open)."""
    monkeypatch.setattr(figures, "reproduce_figure", _slow_figure)  # before the fork: the child has it
    marker, out = tmp_path / "drawing", tmp_path / "out"
    with FigurePool(1) as pool:
        procs = pool._pool.processes
        try:
            with SimSet(out, pool) as files:
                files.draw_reproduction(types.SimpleNamespace(reproduction=str(marker)))
                end = time.monotonic() + 60
                while not marker.exists():
                    assert time.monotonic() < end, "the figure process never began the figure"
                    time.sleep(0.01)
                if ending == "an error":
                    raise KeyboardInterrupt
        except KeyboardInterrupt:
            pass
        # stopped (and joined) while the figure still had DRAW_S to go: it can never write
        assert procs and not any(p.is_alive() for p in procs)
        assert list(out.iterdir()) == []


def test_the_sim_a_folder_held_is_read_without_trusting_the_folder(tmp_path, fifo):
    """sim's note on the set it replaces: a sim.json that is a list crashed the finished run
    (its files never written), a pipe hung it, and files without a sim.json went in silence."""
    import json

    from hmmr_bullet.output.files import provenance
    from hmmr_bullet.output.runs import sim_replaced_note

    setup = types.SimpleNamespace(mode="kinematic", robot=types.SimpleNamespace(name="baxter"))
    plan = types.SimpleNamespace(setup=setup, request=types.SimpleNamespace(methods=("hmmr",)), title="m.npz",
                                 reproduction=None, seed=None)
    res = types.SimpleNamespace(plan=plan)
    assert sim_replaced_note(tmp_path, res) is None  # nothing there
    (tmp_path / "sim.csv").write_text("a,b\n")
    foreign = f"replaced the files in {tmp_path} that sim writes; they were no run's of this version"
    assert sim_replaced_note(tmp_path, res).startswith(foreign)
    for text in ("[1, 2]", '{"a": 1}', "not json"):
        (tmp_path / "sim.json").write_text(text)
        assert sim_replaced_note(tmp_path, res).startswith(foreign), text
    (tmp_path / "sim.json").unlink()
    fifo("sim.json")
    assert sim_replaced_note(tmp_path, res).startswith(foreign)
    (tmp_path / "sim.json").unlink()
    ours = {"mode": "kinematic", "robot": "baxter", "methods": ["hmmr"], "model_file": "m.npz", "seed": None,
            **provenance()}
    (tmp_path / "sim.json").write_text(json.dumps(ours))
    assert sim_replaced_note(tmp_path, res) is None  # the same run again
    (tmp_path / "sim.json").write_text(json.dumps({**ours, "methods": ["gmm", "calinon"]}))
    assert sim_replaced_note(tmp_path, res) == (f"replacing the kinematic run of m.npz on baxter with gmm, calinon in "
                                                f"{tmp_path} by this kinematic run of m.npz on baxter with hmmr")
