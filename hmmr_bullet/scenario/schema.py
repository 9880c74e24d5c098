"""A small declarative validator for scenario files.

Every problem becomes one :class:`ScenarioError` line that names the file and the key,
e.g. ``v_shape.toml: [model] n_states: expected an integer in [1, 500], got 0``.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass
from typing import Any, Callable

from ..core.params import Param
from ..errors import ScenarioError, shown, shown_text
from ..interval import Interval, as_number
from ..limits import MAX_COORD, MAX_NAME_LENGTH, MIN_QUATERNION_NORM

_MISSING = object()
MAX_LIST = 10_000  # entries of any array (points of a polyline, segments, types, starts)
MAX_TEXT = 1_000  # characters of any string
_PLAIN = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")


def plain_name(v: str) -> str | None:
    """Names that become file names: letters, digits, ``_ . -``, no leading dot, at most
    ``MAX_NAME_LENGTH`` characters (so a name can never leave its output folder)."""
    if len(v) > MAX_NAME_LENGTH or not _PLAIN.fullmatch(v):
        cut = v if len(v) <= 40 else v[:37] + "..."
        return (f"expected a plain name (letters, digits, '_', '.', '-'; not starting with '.' or '-'; "
                f"at most {MAX_NAME_LENGTH} characters), got {cut!r}")
    return None


def nonzero(v: list[float]) -> str | None:
    """A quaternion (or any vector) of length at least ``MIN_QUATERNION_NORM``: a shorter one
    has no direction."""
    return (f"expected a quaternion of length at least {MIN_QUATERNION_NORM:g}, got {shown(v)}"
            if math.hypot(*v) < MIN_QUATERNION_NORM else None)


@dataclass(frozen=True)
class Field:
    """One key of a table: its kind, whether it is required, and its default."""

    kind: str  # "int", "float", "str", "bool", "vector", "points", "table", "tables"
    default: Any = _MISSING
    low: float | None = None  # inclusive lower bound for numbers / vector entries
    high: float | None = None
    strict_low: bool = False  # low is exclusive
    choices: tuple[str, ...] | None = None
    length: int | None = None  # vector length
    min_len: int | None = None  # vector length lower bound / number of tables
    fields: dict[str, "Field"] | None = None  # for "table" / "tables"
    check: Callable[[Any], str | None] | None = None  # extra check: returns a message or None
    # the key is read only when the table's key when[0] is one of when[1]: given otherwise it
    # would be silently ignored, so it is refused
    when: tuple[str, tuple[str, ...]] | None = None

    @property
    def required(self) -> bool:
        """True if the key has no default."""
        return self.default is _MISSING

    @property
    def interval(self) -> Interval:
        """The range of a number, or of each entry of a vector (a coordinate's unless the
        field bounds it)."""
        if self.kind in ("int", "float"):
            return Interval(self.kind, self.low, self.high, self.strict_low)
        return Interval("float", -MAX_COORD if self.low is None else self.low,
                        MAX_COORD if self.high is None else self.high, self.strict_low)


def param_field(p: Param, *, required: bool = False, **changes: Any) -> Field:
    """The key of a parameter of :mod:`hmmr_bullet.core.params`: its kind, range, choices and
    default (none if ``required``); ``changes`` narrow it for a scenario, e.g. ``low=2``."""
    f = Field(p.kind, default=_MISSING if required else p.default, low=p.low, high=p.high,
              strict_low=p.strict_low, choices=p.choices, check=p.rule)
    return dataclasses.replace(f, **changes)


def _describe(f: Field) -> str:
    if f.choices:
        return "one of " + ", ".join(repr(c) for c in f.choices)
    if f.kind in ("int", "float"):
        return f.interval.describe()
    if f.kind == "vector":
        n = f"{f.length} numbers" if f.length is not None else "numbers"
        return f"an array of {n}, each {f.interval.words()}"
    if f.kind == "points":
        return f"an array of points (arrays of numbers), each {f.interval.words()}"
    return {"str": "a string", "bool": "true or false", "table": "a table", "tables": "an array of tables"}[f.kind]


def _check_number(v: Any, f: Field) -> bool:
    x = as_number(v, f.kind)
    # past 2^62 an int is not a number of anything we count, and floats overflow
    return x is not None and abs(x) <= 2**62 and f.interval.holds(x)


def validate(data: Any, fields: dict[str, Field], where: str, src: str) -> dict[str, Any]:
    """Validate ``data`` (a parsed TOML table) against ``fields``; fill defaults.

    ``where`` names the table in messages (``"[model]"``; a table inside an array's entry ends
    with a dot, ``"[[types]] #1 timing."``, and its keys are dotted onto it), ``src`` the file.
    """
    table = where.rstrip(".")
    if not isinstance(data, dict):
        raise ScenarioError(f"{src}: {table or 'file'}: expected a table")
    for key in data:
        if key not in fields:
            known = ", ".join(sorted(fields))
            raise ScenarioError(f"{src}: unknown key '{key}' in {table or 'the top level'} (known: {known})")
    out: dict[str, Any] = {}
    for key, f in fields.items():
        label = _label(where, key)
        if key not in data:
            if f.required:
                raise ScenarioError(f"{src}: missing key {label} ({_describe(f)})")
            out[key] = f.default
            continue
        out[key] = validate_value(data[key], f, label, src)
    for key, f in fields.items():
        if f.when is not None and key in data and out[f.when[0]] not in f.when[1]:
            sel, values = f.when
            raise ScenarioError(f"{src}: {_label(where, key)}: used only when {_label(where, sel)} is "
                                f"{' or '.join(repr(v) for v in values)}, here {out[sel]!r} (remove the key)")
    return out


def _label(where: str, key: str) -> str:
    """How a message names ``key`` of the table ``where`` (see :func:`validate`)."""
    return f"{where}{key}" if where.endswith(".") else f"{where} {key}".strip()


def _as_written(v: Any) -> str:
    """``v`` as a message quotes it from a TOML file: its booleans as TOML spells them
    (``true``, not Python's ``True``), the rest as :func:`~hmmr_bullet.errors.shown` does."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return shown_text("[" + ", ".join(_as_written(x) for x in v) + "]")
    if isinstance(v, dict):
        return shown_text("{" + ", ".join(f"{k} = {_as_written(x)}" for k, x in v.items()) + "}")
    return shown(v)


def validate_value(v: Any, f: Field, label: str, src: str) -> Any:
    """``v`` (as TOML gives it: a vector is a list) checked against ``f`` and filled in; else one
    :class:`ScenarioError` line ``"<src>: <label>: expected ..., got ..."``."""
    bad = f"{src}: {label}: expected {_describe(f)}, got {_as_written(v)}"
    if f.kind in ("int", "float"):
        if not _check_number(v, f):
            raise ScenarioError(bad)
        v = int(v) if f.kind == "int" else float(v)
    elif f.kind == "str":
        if isinstance(v, str) and len(v) > MAX_TEXT:
            raise ScenarioError(f"{src}: {label}: expected at most {MAX_TEXT} characters, got {len(v)}")
        if not isinstance(v, str) or (f.choices and v not in f.choices):
            raise ScenarioError(bad)
    elif f.kind == "bool":
        if not isinstance(v, bool):
            raise ScenarioError(bad)
    elif f.kind == "vector":
        # a vector's entries are coordinates unless the field says otherwise: bounded, so
        # nothing downstream overflows float64
        entry = Field("float", low=f.interval.low, high=f.interval.high, strict_low=f.strict_low)
        ok = isinstance(v, list) and len(v) <= MAX_LIST and all(_check_number(x, entry) for x in v)
        ok = ok and (f.length is None or len(v) == f.length) and (f.min_len is None or len(v) >= f.min_len)
        if not ok:
            raise ScenarioError(bad)
        v = [float(x) for x in v]
    elif f.kind == "points":
        num = Field("float", low=f.interval.low, high=f.interval.high)
        ok = isinstance(v, list) and len(v) <= MAX_LIST and (f.min_len is None or len(v) >= f.min_len) and all(
            isinstance(p, list) and p and all(_check_number(x, num) for x in p) for p in v)
        ok = ok and len({len(p) for p in v}) <= 1
        if not ok:
            raise ScenarioError(bad)
        v = [[float(x) for x in p] for p in v]
    elif f.kind == "table":  # [model] at the top; [[types]] #1 timing.end inside an array's entry
        v = validate(v, f.fields or {}, f"{label}." if " " in label else f"[{label}]", src)
    elif f.kind == "tables":
        if isinstance(v, list) and len(v) > MAX_LIST:
            raise ScenarioError(f"{src}: {label}: expected at most {MAX_LIST} [[{label}]] tables, got {len(v)}")
        if not isinstance(v, list) or (f.min_len is not None and len(v) < f.min_len):
            n = f.min_len or 0
            raise ScenarioError(f"{src}: {label}: expected at least {n} [[{label}]] table(s), got "
                                f"{len(v) if isinstance(v, list) else repr(v)}")
        v = [validate(item, f.fields or {}, f"[[{label}]] #{i + 1}", src) for i, item in enumerate(v)]
    if f.check is not None:
        msg = f.check(v)
        if msg:
            raise ScenarioError(f"{src}: {label}: {msg}")
    return v
