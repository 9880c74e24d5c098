"""Reading ``.npy`` / ``.npz`` files that may be hostile: never unpickle, never allocate an
array larger than the memory budget because a header says so, and turn every way numpy can
fail into one ``(reason)`` that callers put in their own one-line error.

``np.load`` trusts the header of each member: a 12 MB file that declares an (800M, 2) array
asks for 12 GB; a member that is not an .npy raises AttributeError; a truncated one
EOFError or ValueError. :func:`load_arrays` reads the header first, checks the size, and
only then reads the data.
"""

from __future__ import annotations

import zipfile
import zlib
from pathlib import Path

import numpy as np

from .limits import MEMORY_BUDGET

_NPY_MAGIC = b"\x93NUMPY"


class Unreadable(Exception):
    """The file is not a readable .npy/.npz; ``str(e)`` says why in a few words."""


def _read_member(f, name: str, budget: int) -> np.ndarray:
    try:
        version = np.lib.format.read_magic(f)
        read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
        shape, fortran, dtype = read(f)
    except (ValueError, OSError, EOFError, SyntaxError, TypeError, KeyError) as e:
        raise Unreadable(f"{name}: not an .npy array ({str(e).splitlines()[0] if str(e) else type(e).__name__})")
    if dtype.hasobject:
        raise Unreadable(f"{name}: holds Python objects (refused: a data file is not code)")
    n = int(np.prod(shape, dtype=np.int64)) if shape else 1
    if n < 0 or n * max(dtype.itemsize, 1) > budget:
        raise Unreadable(f"{name}: declares shape {shape} of {dtype}, more than the "
                         f"{budget / 1024**3:g} GiB budget")
    data = f.read(n * dtype.itemsize)
    if len(data) != n * dtype.itemsize:
        raise Unreadable(f"{name}: truncated ({len(data):,} of {n * dtype.itemsize:,} bytes)")
    a = np.frombuffer(data, dtype=dtype, count=n)
    return (a.reshape(shape[::-1]).T if fortran else a.reshape(shape)).copy()


def load_arrays(path: Path, budget: int = MEMORY_BUDGET) -> np.ndarray | dict[str, np.ndarray]:
    """An ``.npy`` file's array, or an ``.npz`` archive's arrays by name.

    Raises
    ------
    Unreadable
        Anything that is not a complete, plain numeric/string .npy/.npz within ``budget``.
    OSError
        The file cannot be opened (the caller says why: missing, permission).
    """
    with open(path, "rb") as f:
        head = f.read(6)
        f.seek(0)
        if head == _NPY_MAGIC:
            return _read_member(f, "the array", budget)
    try:
        with zipfile.ZipFile(path) as z:
            out, total = {}, 0
            for info in z.infolist():
                name = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
                with z.open(info) as m:
                    out[name] = _read_member(m, name, budget - total)
                total += out[name].nbytes
            return out
    except (zipfile.BadZipFile, zlib.error, EOFError, RuntimeError, NotImplementedError) as e:
        raise Unreadable("unknown format" if isinstance(e, zipfile.BadZipFile) else
                         f"damaged archive ({str(e).splitlines()[0] if str(e) else type(e).__name__})")
