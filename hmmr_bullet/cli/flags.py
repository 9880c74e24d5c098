"""Command-line flags made from the rows of :mod:`hmmr_bullet.core.params`: a parameter's
flag (``--n-states``), its type check and its help text come from its row, so the CLI states
no bound, default or meaning of its own."""

from __future__ import annotations

import argparse
import math
from typing import Any, Callable, Mapping, Sequence

from ..core.params import Param


def flag_name(p: Param, flags: Mapping[str, str] | None = None) -> str:
    """The flag of ``p``: ``flags[p.name]`` if given (``{"random_state": "--seed"}``), else
    ``--`` and the name with dashes (``--n-states``)."""
    return (flags or {}).get(p.name, "--" + p.name.replace("_", "-"))


def param_type(p: Param) -> Callable[[str], Any]:
    """An argparse ``type`` for a number parameter: the text as an int or float within the
    row's range and by its rule, else an ``ArgumentTypeError`` naming the range or the rule
    (argparse prefixes the flag)."""
    if p.kind == "str":
        raise ValueError(f"{p.name}: a parameter with choices takes argparse's choices, not a type")
    parse = int if p.kind == "int" else float
    if p.low is not None and p.high is not None:
        want = f"in {'(' if p.strict_low else '['}{_num(p.low, p)}, {_num(p.high, p)}]"
    else:
        want = " and ".join(([f"{'>' if p.strict_low else '>='} {_num(p.low, p)}"] if p.low is not None else [])
                            + ([f"<= {_num(p.high, p)}"] if p.high is not None else []))
    what = f"{'an integer' if p.kind == 'int' else 'a number'} {want}".strip()

    def check(text: str):
        try:
            v = parse(text)
        except ValueError:
            v = None
        ok = v is not None and (p.kind == "int" or math.isfinite(v)) and (
            p.low is None or (v > p.low if p.strict_low else v >= p.low)) and (p.high is None or v <= p.high)
        if not ok:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        problem = p.rule and p.rule(v)
        if problem:
            raise argparse.ArgumentTypeError(f"{text}: {problem}")
        return v

    check.__name__ = p.kind  # argparse names the type in some messages
    return check


def _num(x: float, p: Param) -> str:
    return f"{int(x)}" if p.kind == "int" else f"{x:g}"


def add_param_flags(parser: argparse.ArgumentParser, params: Sequence[Param], names: Sequence[str] | None = None, *,
                    flags: Mapping[str, str] | None = None, defaults: Mapping[str, Any] | None = None) -> None:
    """Add one flag per parameter to ``parser``.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The (sub)command's parser.
    params : sequence of Param
        The table the flags come from (:data:`~hmmr_bullet.core.params.MODEL_PARAMS`, ...).
    names : sequence of str, optional
        The parameters to add, in this order (default: every row).
    flags : mapping, optional
        Name -> flag, for a flag that is not the name (``{"random_state": "--seed"}``).
    defaults : mapping, optional
        Name -> the command's default where it is not the table's (``{"random_state": 0}``:
        a command is reproducible unless told otherwise).

    Each flag stores into ``args.<name>``; :func:`param_kwargs` collects them.
    """
    table = {p.name: p for p in params}
    defaults = defaults or {}
    for name in names if names is not None else list(table):
        if name not in table:
            raise ValueError(f"no parameter {name!r} in the table (known: {', '.join(table)})")
        p = table[name]
        if name in defaults:
            p.check(defaults[name])  # a command's default is a value of the table's range
        default = defaults.get(name, p.default)
        flag = flag_name(p, flags)
        if p.kind == "str":
            kw: dict[str, Any] = {"choices": p.choices}
        else:
            kw = {"type": param_type(p), "metavar": p.metavar or flag.lstrip("-").upper().replace("-", "_")}
        help_text = f"{p.doc} (default {default})".replace("%", "%%")  # argparse %-formats help
        parser.add_argument(flag, dest=name, default=default, help=help_text, **kw)


def param_kwargs(args: argparse.Namespace, params: Sequence[Param],
                 names: Sequence[str] | None = None) -> dict[str, Any]:
    """The keyword arguments the flags of :func:`add_param_flags` hold: ``{name: value}`` for
    ``names`` (default: every row of ``params``), in that order."""
    return {name: getattr(args, name) for name in (names if names is not None else [p.name for p in params])}
