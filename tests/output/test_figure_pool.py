"""hmmr_bullet.output.figure_pool: figures drawn in a forked process."""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

from hmmr_bullet.output import figure_pool


def _slow_figure(path: Path) -> Path:
    """Stands in for a figure function: a temporary file first, as atomic_write makes one."""
    Path(path.parent / f".{path.name}.abc.tmp").write_bytes(b"half a PNG")
    time.sleep(30)
    return path


def _quick_figure(path: Path) -> Path:
    path.write_text(str(os.getpid()))
    return path


def _stand_in(name: str, args: tuple) -> Path:
    return {"slow": _slow_figure, "quick": _quick_figure}[name](*args)


@pytest.fixture
def figures(monkeypatch):
    """figure_pool._draw calling the stand-ins above (patched before the pool forks)."""
    monkeypatch.setattr(figure_pool, "_draw", _stand_in)


def test_figures_are_drawn_in_one_other_process_in_order(figures, tmp_path):
    paths = [tmp_path / f"{k}.png" for k in range(3)]
    with figure_pool.FigurePool(1) as pool:
        for p in paths:
            pool.draw("quick", p)
        assert pool.paths() == paths
    pids = {p.read_text() for p in paths}
    assert len(pids) == 1 and pids != {str(os.getpid())}
    with figure_pool.FigurePool(0) as pool:  # in this process
        pool.draw("quick", paths[0])
        assert pool.paths() == paths[:1] and paths[0].read_text() == str(os.getpid())


def test_an_error_stops_the_process_and_removes_its_temporary_file(figures, tmp_path):
    target = tmp_path / "fig.png"
    with pytest.raises(KeyboardInterrupt):
        with figure_pool.FigurePool(1) as pool:
            pool.draw("slow", target)
            procs = pool._pool.processes
            end = time.time() + 20
            while not list(tmp_path.glob(".fig.png.*.tmp")) and time.time() < end:
                time.sleep(0.05)
            assert list(tmp_path.glob(".fig.png.*.tmp")), "the stand-in never started"
            raise KeyboardInterrupt
    assert not any(p.is_alive() for p in procs)
    assert not list(tmp_path.iterdir())


def test_the_drawing_process_dies_with_its_parent(survives_its_parent):
    """kill -9 of the parent: the drawing process notices within a second and exits."""
    code = ("import os, sys, time\n"
            "from hmmr_bullet.output.figure_pool import FigurePool\n"
            "pool = FigurePool(1)\n"
            "print(*(p.pid for p in pool._pool.processes), flush=True)\n"
            "time.sleep(60)\n")
    assert not survives_its_parent(code, timeout=10), "the drawing process outlived its parent"


def _never_done(name: str, args: tuple) -> Path:
    time.sleep(30)
    return Path(args[-1])


def test_an_error_while_the_table_is_written_stops_its_figures_at_once(small_run, tmp_path, monkeypatch):
    # write_table removes its temporary folder on an error: the figures still being drawn into
    # it must be stopped first, or one could write the folder back
    from hmmr_bullet.output import report_set

    res, _ = small_run
    monkeypatch.setattr(figure_pool, "_draw", _never_done)  # before the pool forks

    def broken(*args):
        raise OSError("disk full")

    monkeypatch.setattr(report_set, "render_report", broken)
    with figure_pool.FigurePool(1) as pool:
        procs = pool._pool.processes
        with pytest.raises(OSError, match="disk full"):
            report_set.write_table(res, tmp_path, pool=pool)
        # stopped by write_table itself, before its folder went (the check that fails without
        # the abort: the stand-in never writes, so the folder test below passes either way)
        assert procs and not any(p.is_alive() for p in procs)
        assert list(tmp_path.iterdir()) == []  # no temporary folder, no figure
        pool.abort()  # a second stop does nothing


def test_figures_drawn_as_the_jobs_finish_become_the_sets_own(small_run, tmp_path):
    """JobFigures draws each scenario's first-seed figures while the other jobs would run;
    write_table copies them into the set: the same files, byte for byte, as a set that drew
    every figure at the end, and their temporary folder is gone afterwards."""
    from hmmr_bullet.experiments.table import JobResult
    from hmmr_bullet.output.report_set import JobFigures, write_table

    res, whole = small_run
    with figure_pool.FigurePool(1) as pool, JobFigures(pool, tmp_path / "early") as early:
        for sc in res.scenarios:  # as run_jobs calls it, one job at a time (later seeds draw nothing)
            for seed in res.config.seeds:
                first = seed == res.config.seeds[0]
                early.add(sc, seed, JobResult(rows=[], fit={}, first=res.first.get(sc.name) if first else None,
                                              map=res.maps.get(sc.name) if first else None))
        assert set(early.paths) == {f"{n}_reproduce" for n in res.first} | {f"{n}_decision_map" for n in res.maps}
        _, figures = write_table(res, tmp_path, pool=pool, drawn=early.paths)
        folder = next(iter(early.paths.values())).parent
    assert not folder.exists()
    assert sorted(p.name for p in figures.values()) == sorted(p.name for p in (whole / "figures").iterdir())
    for name, path in figures.items():
        assert path.read_bytes() == (whole / "figures" / path.name).read_bytes(), name
    assert (tmp_path / "REPORT.md").read_text() == (whole / "REPORT.md").read_text()
