"""Load your own demonstrations from files -> :class:`~hmmr_bullet.data.synthetic.Demonstrations`.

One demonstration per file; ``path`` is a file or a folder (every ``*.csv``, ``*.npy`` and
``*.npz`` in it, not recursive, sorted by name; names starting with ``.`` are skipped).
Time is in seconds, counted from each file's first sample (so a recorder's Unix time reads),
positions in your own units (velocities come out in units/s). A folder holds demonstration
files or type folders (one per type, named for it), not both; files of other extensions
are not read (:func:`unread_files` lists them).

**CSV** (``.csv``): a header row, then one row per sample. Column ``t`` (time stamps,
strictly increasing); every other column except ``type`` is a position coordinate
(``columns=`` picks some by name, in the order given). An optional ``type`` column labels
the demonstration (any text, e.g. ``left`` or ``2``) and must be the same on every row.
Cells may be padded with spaces; blank lines and a byte-order mark are skipped. Messages name
rows as the file's lines: the header is row 1, the first sample row 2.

**NPY** (``.npy``): one ``(T, 1 + D)`` float array, column 0 the time stamps and columns
1..D the positions. It carries neither column names (they are ``x0 .. x{D-1}`` for
``columns=``) nor a type.

**NPZ** (``.npz``): arrays ``t`` ``(T,)`` and ``x`` ``(T, D)``; optional ``type`` (a 0-d
string or integer, the label) and ``columns`` (``(D,)`` strings, the position names;
without it they are ``x0 .. x{D-1}``). Any other array is an error (a typo such as
``types`` would otherwise be silently ignored). Messages name array entries, 0-based as in
numpy: ``x[12, 1]``.

Each file needs at least ``limits.MIN_SAMPLES`` (5) samples, before and after
resampling; :meth:`TrajectoryModel.fit` then also needs 2 samples per state in all.

Across files: the same number of position columns, and the same names where both files
name them (CSV, NPZ with ``columns``); either every file has a type or none has (then all
share the type ``demo``). Type names are ordered by first appearance in the sorted files.

Resampling (``resample=True``, the default): each demonstration is interpolated with a
cubic spline (scipy's ``make_interp_spline``, k = 3, not-a-knot) onto ``t0 + k * dt`` for
every such time within its own span ``[t0, t_end]``; ``dt`` defaults to the median time step
over all files; a gap over ``limits.MAX_GAP_STEPS`` steps (and ``limits.MIN_GAP_S``) is
refused unless the arm is still around it (the spline would invent the motion). With
``resample=False`` the time stamps must already be uniform (every step within 0.1 % of ``dt``,
the same in every file). Velocities are then estimated by
:func:`hmmr_bullet.core.velocity.savgol_velocity` (Savitzky-Golay cubic, ``velocity_window``
samples, 0 = about T/10).

Every problem is one :class:`~hmmr_bullet.errors.DataError` line naming the file, and the
row and column where there is one.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.features import check_median_length
from ..core.velocity import check_time_step, savgol_velocity
from ..csvfile import read_rows
from ..limits import (MAX_COORD, MAX_GAP_STEPS, MAX_SAMPLES, MAX_TIME_STAMP, MIN_GAP_S, MIN_SAMPLES, MIN_TIME_STEP,
                      name_problem, position_names_problem)
from ..errors import DataError, shown
from ..interval import NUMBER
from ..filekind import home, other_kind
from ..npy import Unreadable, load_arrays
from .bags import BagTopic, check_complete, is_bag, read_bag, still_steps
from .synthetic import Demonstrations

EXTENSIONS = (".csv", ".npy", ".npz")
DEFAULT_TYPE = "demo"  # the one type of files that carry none
UNIFORM_TOL = 1e-3  # resample=False: relative step tolerance (CSV time stamps are rounded)
_NPZ_KEYS = ("t", "x", "type", "columns")


@dataclass
class _Record:
    """One file as read: ``t`` (T,) s, ``x`` (T, D); ``loc(i, j)`` names sample ``i``,
    position column ``j`` (-1: the time stamp) as the user sees it in the file."""

    path: Path
    t: np.ndarray
    x: np.ndarray
    names: tuple[str, ...]
    named: bool  # False: generic names x0.. (NPY, NPZ without `columns`), not compared
    type: str | None
    loc: Callable[[int, int], str]


# ---------------------------------------------------------------------------- public
def demonstration_files(path: str | Path) -> list[Path]:
    """The files :func:`load_demonstrations` reads for ``path`` (a file or a folder).

    In a folder, every entry with a known extension must be a readable regular file: a
    folder named ``x.csv``, a FIFO, a dangling or looping symbolic link is an error naming
    it, never skipped silently.
    """
    try:
        p = Path(path)
        if not p.exists():
            raise DataError(f"{p}: no such file or folder")
        if p.is_dir():
            try:
                entries = sorted(f for f in p.iterdir()
                                 if f.suffix.lower() in EXTENSIONS and not f.name.startswith("."))
            except OSError as e:
                raise DataError(f"{p}: cannot list the folder ({e.strerror or type(e).__name__})") from None
            for f in entries:
                if not f.is_file():
                    raise DataError(f"{f}: not a regular file (a folder, a FIFO, or a dangling or looping "
                                    f"link); move it out of {p}")
            if not entries:
                raise DataError(f"{p}: no {', '.join('*' + e for e in EXTENSIONS)} files in this folder")
            return entries
        if p.suffix.lower() in (".db3", ".mcap"):
            raise DataError(f"{p}: the storage file of a ROS 2 bag: give the bag's folder ({p.parent}) and --topic")
        if p.suffix.lower() not in EXTENSIONS:
            raise DataError(f"{p}: unknown extension '{p.suffix}' (known: {', '.join(EXTENSIONS)})")
        if not p.is_file():
            raise DataError(f"{p}: not a regular file")
        return [p]
    except ValueError as e:
        if isinstance(e, DataError):
            raise
        raise DataError(f"{str(path)!r}: not a valid path") from None


def demonstration_entries(path: str | Path, bags: bool = False) -> list[tuple[Path, str | None]]:
    """The demonstrations :func:`load_demonstrations` reads for ``path``, each with the type its
    folder names: ``path`` a file (or a bag), a folder of them, or a folder of **type folders**
    (one sub-folder per type, named for it, each holding that type's files). ``bags``: ROS
    bags count too (``.bag`` files, ROS 2 bag folders), else only :data:`EXTENSIONS`. A
    leading ``~`` is the home folder."""
    p = Path(home(path))
    try:
        if not p.exists():
            raise DataError(f"{p}: no such file or folder")
        if bags and is_bag(p):
            return [(p, None)]
        if p.is_dir():
            subdirs = sorted(d for d in p.iterdir() if d.is_dir() and not d.name.startswith(".")
                             and not (bags and is_bag(d)))
        else:
            subdirs = []
        if bags:  # where a bag may be: the folder, its folders, and theirs (type folders of bags)
            for d in (p, *subdirs, *(c for s in subdirs for c in _folders(s))):
                check_complete(d)
    except OSError as e:
        raise DataError(f"{p}: cannot list the folder ({e.strerror or type(e).__name__})") from None
    except ValueError as e:
        if isinstance(e, DataError):
            raise
        raise DataError(f"{str(path)!r}: not a valid path") from None
    loose = [f for f in _demonstrations_in(p, bags) if f not in subdirs] if p.is_dir() else []
    typed = [d for d in subdirs if _holds_demonstrations(d, bags)] if loose else []
    if loose and typed:  # which did the user mean? Reading either would drop the other silently
        raise DataError(f"{p}: holds demonstrations ({loose[0].name}{', ...' if len(loose) > 1 else ''}) beside "
                        f"type folders ({', '.join(d.name for d in typed)}): put every demonstration in a type "
                        f"folder, or move the folders out")
    if not subdirs or loose:  # demonstrations in the folder itself; its other folders hold none
        return [(f, None) for f in _entries(p, bags)]
    return [(f, d.name) for d in subdirs for f in _entries(d, bags)]


def _folders(p: Path) -> list[Path]:
    """The folders in ``p``; none if it cannot be listed (``lost+found``)."""
    try:
        return [c for c in p.iterdir() if c.is_dir()]
    except OSError:
        return []


def unread_files(path: str | Path, bags: bool = False) -> list[Path]:
    """The files beside the demonstrations that :func:`load_demonstrations` does not read for
    ``path`` (another extension: a spreadsheet, notes), in the folder or its type folders;
    hidden files are not listed."""
    p = Path(path)
    if not p.is_dir() or (bags and is_bag(p)):  # one file (or bag), given by name
        return []
    folders = sorted({f.parent for f, _ in demonstration_entries(p, bags)} | {p})
    known = EXTENSIONS + ((".bag",) if bags else ())
    return [f for d in folders for f in sorted(d.iterdir())
            if f.is_file() and not f.name.startswith(".") and f.suffix.lower() not in known]


def _holds_demonstrations(p: Path, bags: bool) -> bool:
    """Whether folder ``p`` holds demonstrations; one that cannot be listed (``lost+found``)
    holds none."""
    try:
        return bool(_demonstrations_in(p, bags))
    except DataError:
        return False


def _demonstrations_in(p: Path, bags: bool) -> list[Path]:
    """The entries of folder ``p`` that are demonstrations (files of :data:`EXTENSIONS`, bags).
    With ``bags``, an entry named ``*.bag`` that is neither a file nor a ROS 2 bag folder (a
    pipe, a link to nothing, a folder without ``metadata.yaml``) is an error naming it, never
    skipped."""
    try:
        entries = [f for f in p.iterdir() if not f.name.startswith(".")]
    except OSError as e:
        raise DataError(f"{p}: cannot list the folder ({e.strerror or type(e).__name__})") from None
    found = []
    for f in sorted(entries):
        if bags and is_bag(f):
            found.append(f)
        elif f.suffix.lower() in EXTENSIONS and f.is_file():
            found.append(f)
        elif bags and f.suffix.lower() == ".bag":
            raise DataError(f"{f}: {other_kind(f) or 'not a bag'}, not a ROS bag (a .bag file, or a ROS 2 bag's "
                            f"folder with metadata.yaml); move it out of {p}")
        elif bags and f.suffix.lower() in EXTENSIONS:
            raise DataError(f"{f}: {other_kind(f) or 'not a regular file'}, not a demonstration file; move it out "
                            f"of {p}")
    return found


def _entries(p: Path, bags: bool) -> list[Path]:
    """The files (and bags) of one folder, sorted, or the file itself."""
    if not bags or not p.is_dir():
        return demonstration_files(p)
    found = _demonstrations_in(p, True)
    if not found:
        raise DataError(f"{p}: no ROS bags (.bag files, ROS 2 bag folders) or {', '.join('*' + e for e in EXTENSIONS)} "
                        f"files in this folder")
    return found


def load_demonstrations(path: str | Path, *, dt: float | None = None, columns: Sequence[str] | str | None = None,
                        resample: bool = True, velocity_window: int = 0,
                        bags: BagTopic | None = None) -> Demonstrations:
    """Read demonstrations from a file or folder (formats: the module docstring; ROS bags with
    ``bags``, the topic to read: :mod:`hmmr_bullet.data.bags`).

    ``dt``: the time step (s) to resample to (default: the median step over all files), or,
    with ``resample=False``, the step the files must have (default: theirs).
    ``columns``: position column names, a list or ``"x,y"`` (default: all but ``t``, ``type``).
    ``velocity_window``: Savitzky-Golay window in samples (0: about T/10, at least 5).
    Returns ``positions``/``velocities`` as lists of ``(T_n, D)`` arrays on a uniform grid
    of step ``dt``, ``labels`` (n,) int indices into ``type_names``.
    """
    if isinstance(path, bytes) or not isinstance(path, (str, os.PathLike)):
        raise DataError(f"load_demonstrations: expected a path (str or pathlib.Path), got {shown(path)}")
    if bags is not None and not isinstance(bags, BagTopic):
        raise DataError(f"load_demonstrations: bags: expected a BagTopic (hmmr_bullet.data.bags), got {shown(bags)}")
    if not isinstance(resample, (bool, np.bool_)):
        raise DataError(f"load_demonstrations: resample: expected True or False, got {shown(resample)}")
    cols = _parse_columns(columns)
    if dt is not None:
        check_time_step(dt)
    records = [r for f, kind in demonstration_entries(path, bags is not None) for r in _typed(_read_any(f, cols, bags), kind)]
    for r in records:
        _check_samples(r)
        r.t = r.t - r.t[0]  # time from the first sample: recorders stamp Unix time (1.7e9 s)
    _check_consistent(records)
    labels, type_names = _labels(records)
    if resample:
        step = float(dt) if dt is not None else _median_step(records)
        for r in records:
            _check_gaps(r, step)
        # before resampling: a too fine step would first make millions of samples per file
        check_median_length(int(np.median([_resampled_length(r, step) for r in records])), step)
        positions = [_resample(r, step) for r in records]
    else:
        step = _uniform_step(records, dt)
        positions = [r.x for r in records]
    velocities = [savgol_velocity(x, step, velocity_window) for x in positions]  # checks the window
    return Demonstrations(positions, velocities, labels, type_names, step, columns=records[0].names)


# ---------------------------------------------------------------------------- reading
def _parse_columns(columns) -> tuple[str, ...] | None:
    if columns is None:
        return None
    if not isinstance(columns, str) and not (isinstance(columns, (list, tuple))
                                             and all(isinstance(c, str) for c in columns)):
        raise DataError(f"columns: expected position column names, e.g. 'x,y' or ['x', 'y'], got {shown(columns)}")
    names = [c.strip() for c in columns.split(",")] if isinstance(columns, str) else [c.strip() for c in columns]
    if not names or "" in names:
        raise DataError(f"columns: expected position column names, e.g. 'x,y', got {columns!r}")
    if len(set(names)) != len(names):
        raise DataError(f"columns: a name is repeated in {', '.join(names)}")
    if {"t", "type"} & set(names):
        raise DataError("columns: 't' and 'type' are not position columns")
    return tuple(names)


def _read_any(path: Path, cols: tuple[str, ...] | None, bags: BagTopic | None) -> list[_Record]:
    """One file's record, or one bag's (a record per piece with ``split_gap``)."""
    if bags is None:
        return [_read(path, cols)]
    if not is_bag(path):  # the topic would be ignored: say so rather than read the file without it
        raise DataError(f"{path}: not a ROS bag, and --topic {bags.topic} reads bags (CSV, NPY and NPZ files "
                        "are read without it)")
    if cols is not None:
        raise DataError(f"{path}: --columns names CSV columns; a bag gives x, y, z")
    pieces = read_bag(path, bags)
    return [_Record(path if len(pieces) == 1 else path.with_name(f"{path.name}[{n}]"), t, x, ("x", "y", "z"), True,
                    None, lambda i, j, m=m: f"message {m[i]}" + ("" if j < 0 else f", {'xyz'[j]}"))
            for n, (t, x, m) in enumerate(pieces)]


def _typed(records: list[_Record], kind: str | None) -> list[_Record]:
    """The records with the type their folder names (a file's own type must agree)."""
    if kind is None:
        return records
    for r in records:
        if r.type is not None and r.type != kind:
            raise DataError(f"{r.path}: type '{r.type}', but it is in the folder of type '{kind}'")
        r.type = kind
    return records


def _read(path: Path, cols: tuple[str, ...] | None) -> _Record:
    if path.stat().st_size == 0:
        raise DataError(f"{path}: empty file")
    reader = {".csv": _read_csv, ".npy": _read_npy, ".npz": _read_npz}[path.suffix.lower()]
    return reader(path, cols)


def _select(path: Path, names: Sequence[str], cols: tuple[str, ...] | None) -> list[int]:
    """Indices (into ``names``) of the position columns: ``cols`` or all of them."""
    if cols is None:
        return list(range(len(names)))
    missing = [c for c in cols if c not in names]
    if missing:
        raise DataError(f"{path}: no column '{missing[0]}' (position columns: {', '.join(names) or 'none'})")
    return [list(names).index(c) for c in cols]


def _read_csv(path: Path, cols: tuple[str, ...] | None) -> _Record:
    lines = read_rows(path, "a demonstration CSV", " (use .npy or .npz for long recordings)")
    if not lines:
        raise DataError(f"{path}: empty file")
    head_row, header = lines[0]
    if "" in header:
        raise DataError(f"{path}: row {head_row}: column {header.index('') + 1} has no name")
    dup = [h for h in header if header.count(h) > 1]
    if dup:
        raise DataError(f"{path}: row {head_row}: column '{dup[0]}' appears twice")
    if "t" not in header:
        # the header is not quoted: the file may not be a demonstration at all
        raise DataError(f"{path}: no 't' column in the header (row {head_row}, {len(header)} columns)")
    pos_names = [h for h in header if h not in ("t", "type")]
    sel = [pos_names[i] for i in _select(path, pos_names, cols)]
    idx = [header.index("t")] + [header.index(n) for n in sel]
    data = lines[1:]
    rows = np.array([r for r, _ in data], dtype=int)
    values = np.empty((len(data), len(idx)))
    for n, (row, cells) in enumerate(data):
        if len(cells) != len(header):
            raise DataError(f"{path}: row {row} has {len(cells)} cells, the header has {len(header)}")
        for j, c in enumerate(idx):
            cell = cells[c]
            try:
                if not NUMBER.fullmatch(cell):
                    raise ValueError
                values[n, j] = float(cell)
            except ValueError:
                cut = cell if len(cell) <= 30 else cell[:27] + "..."
                raise DataError(f"{path}: row {row}, column '{header[c][:30]}': "
                                f"{cut!r} is not a number") from None
    kind = None
    if "type" in header and data:
        k = header.index("type")
        kind = data[0][1][k]
        for row, cells in data:
            if cells[k] != kind:
                raise DataError(f"{path}: row {row}, column 'type': {cells[k]!r} differs from {kind!r} "
                                f"in row {data[0][0]} (one type per file)")
        if not kind:
            raise DataError(f"{path}: row {data[0][0]}, column 'type' is empty")
    names = tuple(sel)
    loc = lambda i, j: f"row {rows[i]}, column '{'t' if j < 0 else names[j]}'"
    return _Record(path, values[:, 0], values[:, 1:], names, True, kind, loc)


def _numeric(path: Path, what: str, a: np.ndarray, ndim: int) -> np.ndarray:
    if a.ndim != ndim:
        shape = "(T,)" if ndim == 1 else "(T, D)"
        raise DataError(f"{path}: {what} has shape {a.shape}, expected {shape}")
    if a.dtype.kind not in "iuf":
        raise DataError(f"{path}: {what} holds {a.dtype} values, expected numbers")
    return a.astype(float)


def _load_npy_like(path: Path):
    try:
        return load_arrays(path)  # never unpickled, never larger than the memory budget
    except Unreadable as e:
        raise DataError(f"{path}: not a readable {path.suffix} file ({e})") from None
    except OSError as e:
        raise DataError(f"{path}: cannot read ({e.strerror or type(e).__name__})") from None


def _read_npy(path: Path, cols: tuple[str, ...] | None) -> _Record:
    a = _load_npy_like(path)
    if not isinstance(a, np.ndarray):  # an .npz archive renamed to .npy
        raise DataError(f"{path}: an .npz archive, not an .npy array")
    a = _numeric(path, "the array", a, 2)
    if a.shape[1] < 2:
        raise DataError(f"{path}: the array has shape {a.shape}, expected (T, 1 + D): t, then positions")
    generic = tuple(f"x{j}" for j in range(a.shape[1] - 1))
    src = _select(path, generic, cols)
    names = tuple(generic[j] for j in src)
    loc = lambda i, j: f"array[{i}, {0 if j < 0 else src[j] + 1}]"
    return _Record(path, a[:, 0], a[:, [j + 1 for j in src]], names, False, None, loc)


def _read_npz(path: Path, cols: tuple[str, ...] | None) -> _Record:
    arrays = _load_npy_like(path)
    if isinstance(arrays, np.ndarray):
        raise DataError(f"{path}: an .npy array, not an .npz archive")
    extra = sorted(set(arrays) - set(_NPZ_KEYS))
    if extra:
        raise DataError(f"{path}: unexpected array '{extra[0]}' (known: {', '.join(_NPZ_KEYS)})")
    for key in ("t", "x"):
        if key not in arrays:
            raise DataError(f"{path}: no array '{key}' (an .npz needs t (T,) and x (T, D))")
    t = _numeric(path, "t", arrays["t"], 1)
    x = _numeric(path, "x", arrays["x"], 2)
    if len(t) != len(x):
        raise DataError(f"{path}: t has {len(t)} samples, x has {len(x)}")
    if "columns" in arrays:
        c = arrays["columns"]
        if c.dtype.kind != "U" or c.shape != (x.shape[1],):
            raise DataError(f"{path}: columns must be {x.shape[1]} strings, one per column of x, "
                            f"got {c.dtype} {c.shape}")
        all_names, named = tuple(str(s) for s in c), True
    else:
        all_names, named = tuple(f"x{j}" for j in range(x.shape[1])), False
    src = _select(path, all_names, cols)
    names = tuple(all_names[j] for j in src)
    loc = lambda i, j: f"t[{i}]" if j < 0 else f"x[{i}, {src[j]}]"
    return _Record(path, t, x[:, src], names, named, _npz_type(path, arrays.get("type")), loc)


def _npz_type(path: Path, a: np.ndarray | None) -> str | None:
    if a is None:
        return None
    if a.shape != () or a.dtype.kind not in "USiu":
        raise DataError(f"{path}: type must be one string or integer (0-d), got {a.dtype} {a.shape}")
    v = a.item()
    try:
        v = v.decode("utf-8") if isinstance(v, bytes) else str(v)
    except UnicodeDecodeError:
        raise DataError(f"{path}: type {shown(v)} is not UTF-8 text") from None
    if not v.strip():
        raise DataError(f"{path}: type is empty")
    return v.strip()


# ---------------------------------------------------------------------------- checks
def _check_samples(r: _Record) -> None:
    """Position names the results can hold, finite values, enough samples, strictly
    increasing time stamps."""
    problem = position_names_problem(r.names) if r.named else None
    if problem:  # the names listed unless one of them would garble the line
        listed = "" if any(map(name_problem, r.names)) else f" ({', '.join(r.names)})"
        raise DataError(f"{r.path}: position columns{listed}: {problem}")
    problem = r.type and name_problem(r.type)
    if problem:
        raise DataError(f"{r.path}: type {shown(r.type)} {problem}")
    if len(r.t) == 0:
        raise DataError(f"{r.path}: no samples (a header or empty arrays only)")
    if r.x.ndim != 2 or r.x.shape[1] == 0:
        raise DataError(f"{r.path}: no position columns (besides t and type)")
    if len(r.t) > MAX_SAMPLES:
        raise DataError(f"{r.path}: {len(r.t):,} samples; at most {MAX_SAMPLES:,} per demonstration")
    tx = np.column_stack([r.t, r.x])
    bad = ~np.isfinite(tx)
    if bad.any():
        i, j = np.argwhere(bad)[0]  # row-major: the first bad sample, then its first bad column
        raise DataError(f"{r.path}: {r.loc(i, j - 1)} is {tx[i, j]} (NaN and inf are not allowed)")
    big = np.abs(r.x) > MAX_COORD
    if big.any():
        i, j = np.argwhere(big)[0]
        raise DataError(f"{r.path}: {r.loc(i, j)} is {r.x[i, j]:.3g}; positions are bounded by "
                        f"{MAX_COORD:g} (rescale your units)")
    late = np.flatnonzero(np.abs(r.t) > MAX_TIME_STAMP)
    if late.size:
        i = late[0]
        raise DataError(f"{r.path}: {r.loc(i, -1)}: time {r.t[i]:.3g}; time stamps are bounded by "
                        f"{MAX_TIME_STAMP:g} s (are they in seconds?)")
    if len(r.t) < MIN_SAMPLES:
        raise DataError(f"{r.path}: {len(r.t)} samples, at least {MIN_SAMPLES} needed")
    back = np.flatnonzero(np.diff(r.t) <= 0)
    if back.size:
        i = back[0] + 1
        raise DataError(f"{r.path}: {r.loc(i, -1)}: time {r.t[i]:.10g} is not after {r.t[i - 1]:.10g} "
                        f"(time stamps must increase strictly)")
    short = np.flatnonzero(np.diff(r.t) < MIN_TIME_STEP)
    if short.size:
        i = short[0] + 1
        raise DataError(f"{r.path}: {r.loc(i, -1)}: a time step of {r.t[i] - r.t[i - 1]:.3g} s; at least "
                        f"{MIN_TIME_STEP:g} s (are the time stamps in seconds?)")


def _check_gaps(r: _Record, step: float) -> None:
    """No gap in the time stamps over :data:`~hmmr_bullet.limits.MAX_GAP_STEPS` steps (the
    median's or the resampling ``step``, whichever is longer) and over
    :data:`~hmmr_bullet.limits.MIN_GAP_S`, while the arm moves: the spline would invent the
    motion across it (across a 2 s gap at 50 Hz it can swing far outside the recording's range). A gap in
    a pause (still before, across and after it: a recorder that stops while nothing moves) is
    bridged."""
    steps = np.diff(r.t)
    median = float(np.median(steps))
    gaps = np.flatnonzero(steps > max(MAX_GAP_STEPS * max(median, step), MIN_GAP_S))
    still = still_steps(r.t, r.x) if gaps.size else None  # the common case: no gap, nothing more to look at
    for i in gaps:
        if not still[max(i - 1, 0):i + 2].all():
            raise DataError(f"{r.path}: {r.loc(i + 1, -1)}: {steps[i]:.3g} s since the sample before, "
                            f"{steps[i] / median:.0f}x the median step ({median:.3g} s), while the arm moves; "
                            "resampling would invent the motion in between: cut the recording there")


def _check_consistent(records: list[_Record]) -> None:
    """Same dimension everywhere, the same names where named, a type on all files or none."""
    first = records[0]
    named = next((r for r in records if r.named), None)
    for r in records[1:]:
        if r.x.shape[1] != first.x.shape[1]:
            raise DataError(f"{r.path}: {r.x.shape[1]} position columns ({', '.join(r.names)}), but "
                            f"{first.path.name} has {first.x.shape[1]} ({', '.join(first.names)})")
        if (r.type is None) != (first.type is None):
            has, hasnt = (first, r) if r.type is None else (r, first)
            raise DataError(f"{hasnt.path}: no type, but {has.path.name} has one "
                            f"(give every file a type, or none)")
    for r in records:
        if r.named and named is not None and r.names != named.names:
            raise DataError(f"{r.path}: position columns ({', '.join(r.names)}) differ from "
                            f"({', '.join(named.names)}) in {named.path.name}")


def _labels(records: list[_Record]) -> tuple[np.ndarray, tuple[str, ...]]:
    """Type index per file; names in order of first appearance."""
    kinds = [DEFAULT_TYPE if r.type is None else r.type for r in records]
    names = tuple(dict.fromkeys(kinds))
    return np.array([names.index(k) for k in kinds], dtype=int), names


# ---------------------------------------------------------------------------- time
def _resample(r: _Record, dt: float) -> np.ndarray:
    """Positions ``(n, D)`` on ``t0 + k * dt`` within ``[t0, t_end]`` (cubic spline)."""
    from scipy.interpolate import make_interp_spline  # scipy's splines: only resampling reads load them

    span = r.t[-1] - r.t[0]
    n = _resampled_length(r, dt)
    if n < MIN_SAMPLES:
        raise DataError(f"{r.path}: spans {span:g} s, only {n} samples at dt = {dt:g} s; "
                        f"at least {MIN_SAMPLES} needed (use a smaller dt)")
    if n > MAX_SAMPLES:
        raise DataError(f"{r.path}: {n:,} samples at dt = {dt:g} s; at most {MAX_SAMPLES:,} (use a larger --dt)")
    grid = r.t[0] + np.arange(n) * dt
    return make_interp_spline(r.t, r.x, k=3, axis=0)(grid)


def _resampled_length(r: _Record, dt: float) -> int:
    """The samples of ``r`` resampled to step ``dt``: on ``t0 + k dt`` within its span (the small
    slack keeps the last time itself when the span is a whole number of steps up to rounding)."""
    return int(np.floor((r.t[-1] - r.t[0]) / dt * (1 + 1e-9))) + 1


def _median_step(records: list[_Record]) -> float:
    return float(np.median(np.concatenate([np.diff(r.t) for r in records])))


def _uniform_step(records: list[_Record], dt: float | None) -> float:
    """The common time step of already uniform files; an error naming the first odd row."""
    step = float(dt) if dt is not None else _median_step(records)
    for r in records:
        off = np.flatnonzero(np.abs(np.diff(r.t) - step) > UNIFORM_TOL * step)
        if off.size:
            i = off[0] + 1
            raise DataError(f"{r.path}: {r.loc(i, -1)}: time step {r.t[i] - r.t[i - 1]:g} s differs from "
                            f"dt = {step:g} s (without resampling the steps must be uniform)")
    return step
