"""Result files: CSV and JSON written atomically, and the provenance every result carries
(package versions and the git revision)."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
from importlib import metadata
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

import numpy as np

from ..atomic import atomic_write
from ..errors import cannot_write

#: significant digits of every float in a CSV: a coordinate near the bound of 1e6 units keeps
#: 1e-4 units, so that a motion far from the origin is not rounded away
DIGITS = 10
_FLOAT = f"%.{DIGITS}g"

_PACKAGES = ("hmmr-bullet", "numpy", "scipy", "hmmlearn", "scikit-learn", "matplotlib", "pybullet", "yourdfpy")


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (float, np.floating)):
        return "nan" if math.isnan(v) else _FLOAT % float(v)
    return str(v)


def write_csv(path: str | Path, rows: list[dict[str, Any]], columns: Iterable[str]) -> Path:
    """Rows as CSV with a fixed column order; floats to :data:`DIGITS` significant digits."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    cols = list(columns)
    w.writerow(cols)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in cols])
    return atomic_write(path, buf.getvalue())


def write_numeric_csv(path: str | Path, columns: Iterable[str], values: np.ndarray) -> Path:
    """A float array ``values`` (rows, columns) as CSV, formatted as :func:`write_csv` does
    (:data:`DIGITS` significant digits, ``nan``), in one numpy call instead of a Python call per cell."""
    cols = list(columns)
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(cols)
    np.savetxt(buf, np.asarray(values, dtype=float).reshape(-1, len(cols)), fmt=_FLOAT, delimiter=",")
    return atomic_write(path, buf.getvalue())


def jsonable(v: Any) -> Any:
    """Numpy scalars/arrays to plain Python; NaN/inf to None (JSON has no NaN)."""
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    if isinstance(v, np.ndarray):
        return jsonable(v.tolist())
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    return v


def write_json(path: str | Path, obj: dict[str, Any]) -> Path:
    """``obj`` as indented JSON (numpy values made plain, NaN/inf as null), atomically."""
    return atomic_write(path, json.dumps(jsonable(obj), indent=2, sort_keys=False) + "\n")


def git_revision() -> str | None:
    """The checkout's commit (with ``+dirty`` if it has local changes), or None."""
    root = Path(__file__).resolve().parents[2]
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True,
                             timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=root,
                               capture_output=True, text=True, timeout=5).stdout.strip()
        return rev + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return None


def provenance() -> dict[str, Any]:
    """Versions of Python and the packages results depend on, and the git revision."""
    versions = {"python": sys.version.split()[0]}
    for name in _PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {"versions": versions, "git_revision": git_revision()}


def header(sc, methods, **extra) -> dict[str, Any]:
    """What every results JSON starts with: the scenario (as parsed), its file, the methods,
    ``extra``, and the provenance."""
    return {"scenario": sc.raw, "scenario_file": sc.source, "methods": list(methods), **extra, **provenance()}


#: what names a run in its results JSON (:func:`header`, a table's ``report.json``), with
#: the type each holds: two runs that differ in one of these are different runs
RUN_KEYS = {"scenario": dict, "scenario_file": str, "model_file": str, "scenarios": list, "methods": list,
            "seed": int, "seeds": list, "sweep": dict, "config": dict, "starts": list, "n_steps": int}
#: a results JSON larger than this is no index of ours (the largest, a table's, holds its fits)
MAX_INDEX_BYTES = 64 * 2**20


def read_index(index: Path) -> dict | None:
    """A results JSON of ours at ``index`` (a dict with the provenance), or None: nothing
    there, not a regular file (a pipe would be read forever, a device without end), larger
    than :data:`MAX_INDEX_BYTES`, not JSON, or no results JSON of ours."""
    try:
        if not index.is_file() or index.stat().st_size > MAX_INDEX_BYTES:
            return None
        old = json.loads(index.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return old if isinstance(old, dict) and "versions" in old else None


def earlier_run(index: Path, entries: Sequence[str]) -> dict | str | None:
    """What the set ``entries`` of ``index``'s folder was, read before a run replaces it:
    ``index`` (the set's results JSON)'s :data:`RUN_KEYS` (a table's ``config`` without the
    scenarios as typed: ``scenarios`` names their files); ``"foreign"`` when an entry is there
    but ``index`` is no results JSON of ours (not a regular file, too large, not JSON, no
    provenance, a key of another type); None when none of ``entries`` is there."""
    if not any((index.parent / e).exists() or (index.parent / e).is_symlink() for e in entries):
        return None
    old = read_index(index)
    if old is None:
        return "foreign"
    run = {k: old.get(k) for k in RUN_KEYS}
    if any(v is not None and not isinstance(v, RUN_KEYS[k]) for k, v in run.items()):
        return "foreign"
    if run["config"] is not None:
        run["config"] = {k: v for k, v in run["config"].items() if k != "scenarios"}
    return run


def _words(run: dict) -> str:
    """``the run of v_shape.toml (gmm, hmmr; seeds 0..1)``, from :func:`earlier_run`'s dict."""
    config = run["config"] or {}
    what = run["scenario_file"] or run["model_file"] or ", ".join(map(str, run["scenarios"] or ()))
    seeds = run["seeds"] or config.get("seeds") or ([run["seed"]] if run["seed"] is not None else [])
    seeds = seeds if isinstance(seeds, list) else []
    shown = (f"seed {seeds[0]}" if len(seeds) == 1 else f"seeds {seeds[0]}..{seeds[-1]}" if seeds else "")
    methods = run["methods"] or config.get("methods") or []
    listed = ", ".join(map(str, methods)) if isinstance(methods, list) else ""
    inside = "; ".join(part for part in (listed, shown) if part)
    return f"the run of {what or 'an unnamed scenario'}" + (f" ({inside})" if inside else "")


def replaced_note(before: dict | str | None, index: Path) -> str | None:
    """A note when the set just written under ``index`` replaced another run's (``before``:
    :func:`earlier_run`, read before the run wrote): what that was. None when nothing was
    there or the same run was made again."""
    if before is None or (isinstance(before, dict) and before == earlier_run(index, (index.name,))):
        return None
    if before == "foreign":
        return (f"replaced the files in {index.parent} that this command writes; they were no run's of this "
                f"version (no readable {index.name} beside them)")
    return f"replaced {_words(before)} in {index.parent}"


#: the glob of the folders :func:`staged` and :func:`swap_in` make inside an output folder
STAGE_GLOB = ".*-*.tmp"


def clear_stale_stages(out: str | Path) -> list[Path]:
    """Remove the folders a killed run left staged in ``out`` (:data:`STAGE_GLOB`); returns
    them. Only for a folder the caller holds locked: then no other run is writing into one."""
    stale = [p for p in Path(out).glob(STAGE_GLOB) if p.is_dir() and not p.is_symlink()]
    for p in stale:
        shutil.rmtree(p, ignore_errors=True)
    return stale


def new_stage(out: str | Path, prefix: str) -> Path:
    """A fresh hidden folder inside ``out`` (created if needed), named to match
    :data:`STAGE_GLOB`: one a killed run leaves behind is removed by the next run into ``out``."""
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        return Path(tempfile.mkdtemp(prefix=f".{prefix}-", suffix=".tmp", dir=out))
    except OSError as e:
        raise cannot_write(out, e) from None


@contextlib.contextmanager
def staged(out: str | Path, prefix: str) -> Iterator[Path]:
    """A fresh temporary folder inside ``out`` (:func:`new_stage`) to write a result set into,
    for :func:`swap_in`; removed, with whatever is left in it, when the block ends."""
    tmp = new_stage(out, prefix)
    try:
        yield tmp
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def swap_in(tmp: Path, out: Path, names: Sequence[str]) -> None:
    """Replace the set of entries ``names`` (files or folders) of ``out`` by those written in
    ``tmp``, as a whole: an entry of ``names`` that ``tmp`` does not hold goes too.

    ``names[0]`` is the set's index (``REPORT.md``, ``sim.csv``): it goes out first and comes
    in last, so an index in ``out`` always belongs to the entries beside it, and a run
    interrupted before the swap leaves the old set whole.
    """
    old = Path(tempfile.mkdtemp(prefix=".old-", suffix=".tmp", dir=out))
    try:
        for name in names:  # the index first: from here on it presents no old entry
            if (out / name).exists():
                os.replace(out / name, old / name)
        for name in reversed(names):  # the index last
            if (tmp / name).exists():
                os.replace(tmp / name, out / name)
    finally:
        shutil.rmtree(old, ignore_errors=True)
