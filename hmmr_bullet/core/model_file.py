"""The file format of a fitted model: one ``.npz`` of arrays plus a JSON metadata string.

Reading checks everything a hand-edited or damaged file can get wrong (shapes, dtypes,
finiteness, probabilities, format version) and reports it as one :class:`ModelError` line;
never unpickles. :class:`~hmmr_bullet.core.model.TrajectoryModel` rebuilds itself from
what :func:`read_model_file` returns.
"""

from __future__ import annotations

import dataclasses
import io
import json
import os
import types
import typing
from pathlib import Path

import numpy as np

from ..filekind import home
from ..atomic import atomic_write
from ..errors import ModelError, shown
from ..limits import BAXTER_SIDES, MAX_NAME_LENGTH, name_problem, position_names_problem
from ..npy import Unreadable, load_arrays

FORMAT_NAME = "hmmr_bullet.TrajectoryModel"  # the "format" of a saved model's metadata
FORMAT_VERSION = 1  # bumped whenever a saved model changes in a way older readers cannot read


#: What a model fitted on an arm's recordings keeps of them (attributes ``robot_``, ``frame_``,
#: ``units_``, ``arm_``; None where unknown): the arm (a name of :mod:`hmmr_bullet.robot`), the
#: frame of the positions, ``"m"`` where they are metres and the time real seconds (ROS bags),
#: and Baxter's side. A sim of such a model keeps its metres and seconds, on the same arm where
#: it is known.
RECORDING_KEYS = ("robot", "frame", "units", "arm")


def write_model_file(path: str | Path, arrays: dict[str, np.ndarray], meta: dict) -> Path:
    """Write ``arrays`` and ``meta`` (plus ``format``/``format_version``) atomically to ``path``."""
    meta = {"format": FORMAT_NAME, "format_version": FORMAT_VERSION, **meta}
    buf = io.BytesIO()
    np.savez(buf, metadata=np.array(json.dumps(meta, default=_json_scalar)), **arrays)
    return atomic_write(path, buf.getvalue())


def saved_metadata(meta: dict) -> dict:
    """``meta`` as :func:`read_model_file` will read it back from the file (through JSON)."""
    return json.loads(json.dumps(meta, default=_json_scalar))


def _json_scalar(v):
    """numpy scalars among the hyper-parameters (``TrajectoryModel(np.int64(6))``) as Python's."""
    if isinstance(v, np.generic):
        return v.item()
    raise ModelError(f"cannot save a {type(v).__name__} in the model metadata; hyper-parameters must be numbers")


_REQUIRED = ("means_", "covars_", "startprob_", "transmat_", "weights_", "phase_", "hmm_means", "hmm_covars",
             "scaler_mean", "scaler_std")


def read_model_file(path: Path) -> tuple[dict[str, np.ndarray], dict]:
    """The arrays and the parsed metadata of a saved model, or a one-line ModelError."""
    if not path.exists():
        raise ModelError(f"{path}: no such model file")
    if not path.is_file():
        raise ModelError(f"{path}: not a file")
    try:
        arrays = load_arrays(path)  # never unpickled, never larger than the memory budget
    except Unreadable as e:
        raise ModelError(f"{path}: not a model file (not a readable .npz archive: {e})") from None
    except (OSError, ValueError) as e:
        raise ModelError(f"{path}: cannot read ({getattr(e, 'strerror', None) or type(e).__name__})") from None
    if isinstance(arrays, np.ndarray):
        raise ModelError(f"{path}: not a model file (an .npy array, not an .npz archive)")
    raw = arrays.pop("metadata", None)
    if raw is None or raw.shape != () or raw.dtype.kind != "U":
        raise ModelError(f"{path}: not a model file (no metadata entry)")
    try:
        meta = json.loads(raw.item())
    except (ValueError, RecursionError):
        raise ModelError(f"{path}: the metadata is not valid JSON (or nested too deeply)") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        got = meta.get("format") if isinstance(meta, dict) else None
        raise ModelError(f"{path}: not a model file (format {got!r}, expected {FORMAT_NAME!r})")
    version = meta.get("format_version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise ModelError(f"{path}: format_version must be an integer >= 1, got {version!r}")
    if version > FORMAT_VERSION:
        raise ModelError(f"{path}: written by a newer hmmr_bullet (format {version}); "
                         f"this version reads format {FORMAT_VERSION}")
    missing = [k for k in _REQUIRED if k not in arrays]
    if missing:
        raise ModelError(f"{path}: missing array{'s' if len(missing) > 1 else ''} {', '.join(missing)}")
    return arrays, meta


def check_saved_arrays(a: dict[str, np.ndarray], D: int) -> None:
    """Shapes consistent with K states in 2D features, floats, finite, probabilities."""
    w = a["weights_"]
    if w.ndim != 1 or len(w) < 1:
        raise ModelError(f"array 'weights_' has shape {w.shape}, expected (K,) with K >= 1 states")
    K, F = len(w), 2 * D
    st = a.get("state_types_")
    n_types = st.shape[1] if st is not None and st.ndim == 2 and st.shape[1] >= 1 else "n_types >= 1"
    want = {"means_": (K, F), "covars_": (K, F, F), "startprob_": (K,), "transmat_": (K, K), "weights_": (K,),
            "phase_": (K,), "hmm_means": (K, F), "hmm_covars": (K, F, F), "scaler_mean": (F,), "scaler_std": (F,),
            "state_types_": (K, n_types), "bounds_": (2, D)}
    for key, arr in a.items():
        if key not in want:
            raise ModelError(f"unexpected array '{key}'")
        if arr.shape != want[key]:
            raise ModelError(f"array '{key}' has shape {arr.shape}, expected {want[key]} "
                             f"(K = {K} states from weights_, D = {D} from n_dim)")
        if arr.dtype not in (np.float32, np.float64):
            raise ModelError(f"array '{key}' holds {arr.dtype} values, expected float64")
        if not np.all(np.isfinite(arr)):
            raise ModelError(f"array '{key}' contains NaN or inf")
    if np.any(a["scaler_std"] <= 0):
        raise ModelError("array 'scaler_std' must be positive")
    if "bounds_" in a and np.any(a["bounds_"][0] > a["bounds_"][1]):
        raise ModelError("array 'bounds_': its first row (lowest per axis) must not exceed its second (highest)")
    for key in ("covars_", "hmm_covars"):
        c = a[key]
        if not np.allclose(c, c.transpose(0, 2, 1), rtol=1e-9, atol=1e-12 * np.abs(c).max()):
            raise ModelError(f"array '{key}' is not symmetric: a covariance must be")
    dists = [("startprob_", a["startprob_"]), ("transmat_", a["transmat_"]), ("weights_", a["weights_"])]
    if "state_types_" in a:  # each state's share of every type
        dists.append(("state_types_", a["state_types_"]))
    for key, arr in dists:
        if np.any(arr < 0) or not np.allclose(arr.sum(-1), 1.0, atol=1e-6):
            raise ModelError(f"array '{key}' is not a probability distribution (rows must sum to 1)")


def saved_record(meta: dict, key: str, cls):
    """The metadata's ``key``, a dict of dataclass ``cls``'s fields (every field without a
    default, none it does not have), each value of its field's type (``int``, ``float``,
    ``bool``, ``str``, lists and ``| None`` of them), as ``cls``; else one :class:`ModelError`
    line naming the field."""
    record = meta.get(key)
    hints = typing.get_type_hints(cls)
    required = {f.name for f in dataclasses.fields(cls)
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING}
    if not isinstance(record, dict) or not required <= set(record) <= set(hints):
        raise ModelError(f"metadata '{key}' is missing or incomplete")
    for name, value in record.items():
        if not _conforms(value, hints[name]):
            raise ModelError(f"metadata '{key}' '{name}': expected {_type_name(hints[name])}, got {shown(value)}")
    return cls(**record)


def _conforms(v, hint) -> bool:
    """Whether the JSON value ``v`` is of the type ``hint`` (a float may be written as an int)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is list:
        return isinstance(v, list) and all(_conforms(x, args[0]) for x in v)
    if origin in (typing.Union, types.UnionType):
        return any(_conforms(v, a) for a in args)
    if hint is type(None):
        return v is None
    if hint is float:
        return isinstance(v, (int, float)) and not isinstance(v, bool)
    return isinstance(v, hint) and (hint is bool or not isinstance(v, bool))


def _type_name(hint) -> str:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is list:
        return f"a list of {_type_name(args[0])}"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in args)
    return {int: "int", float: "float", bool: "bool", str: "str", type(None): "None"}.get(hint, str(hint))


def saved_names(meta: dict, D: int, n_types: int | None) -> dict[str, tuple[str, ...] | None]:
    """The optional names of the metadata, checked: ``columns`` (``D`` position names) and
    ``type_names`` (``n_types``; none without a ``state_types_`` array)."""
    out = {}
    for key, n in (("columns", D), ("type_names", n_types)):
        v = meta.get(key)
        ok = v is None or (isinstance(v, list) and len(v) == n and all(isinstance(x, str) and len(x) <= MAX_NAME_LENGTH
                                                                       for x in v))
        if not ok:
            want = (f"{n} names of at most {MAX_NAME_LENGTH} characters" if n is not None
                    else "none: the file has no state_types_ array")
            raise ModelError(f"metadata '{key}': expected {want}, got {shown(v)}")
        problem = position_names_problem(v) if key == "columns" and v is not None else None
        if problem:
            raise ModelError(f"metadata 'columns': {problem}")
        bad = next(((x, p) for x in v or () for p in [name_problem(x)] if p), None)
        if bad:  # a type's name: the terminal, the CSVs and the figures show it
            raise ModelError(f"metadata '{key}': the name {shown(bad[0])} {bad[1]}")
        out[key] = None if v is None else tuple(v)
    return out


def saved_recording(meta: dict) -> dict[str, str | None]:
    """The metadata's :data:`RECORDING_KEYS`, checked: names, ``units`` none or ``"m"``,
    ``arm`` one of Baxter's sides."""
    out = {}
    for key in RECORDING_KEYS:
        v = meta.get(key)
        if v is not None and not (isinstance(v, str) and 0 < len(v) <= MAX_NAME_LENGTH):
            raise ModelError(f"metadata '{key}': expected a name of 1-{MAX_NAME_LENGTH} characters, got {shown(v)}")
        problem = v is not None and name_problem(v)
        if problem:
            raise ModelError(f"metadata '{key}': the name {shown(v)} {problem}")
        if key == "units" and v not in (None, "m"):  # the one unit a recording is known in
            raise ModelError(f"metadata 'units': expected 'm' (metres and seconds) or none, got {shown(v)}")
        if key == "arm" and v not in (None, *BAXTER_SIDES):
            raise ModelError(f"metadata 'arm': expected {' or '.join(map(repr, BAXTER_SIDES))} (Baxter's side), "
                             f"got {shown(v)}")
        out[key] = v
    return out


def file_path(path, what: str) -> Path:
    """``path`` as a Path, a leading ``~`` read as the home folder, or one :class:`ModelError`
    line naming ``what`` (``save``, ``load``): a str or an ``os.PathLike``."""
    if not isinstance(path, (str, os.PathLike)):  # bytes are neither
        raise ModelError(f"{what}: expected a file path (str or pathlib.Path), got {shown(path)}")
    return Path(home(path))
