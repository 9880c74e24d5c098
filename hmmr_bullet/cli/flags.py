"""Command-line flags made from the rows of :mod:`hmmr_bullet.core.params`: a parameter's
flag (``--n-states``), its type check and its help text come from its row, so the CLI states
no bound, default or meaning of its own."""

from __future__ import annotations

import argparse
from typing import Any, Callable, Mapping, Sequence

from ..core.params import Param
from ..interval import INTEGER, NUMBER, Interval


def flag_name(p: Param, flags: Mapping[str, str] | None = None) -> str:
    """The flag of ``p``: ``flags[p.name]`` if given (``{"random_state": "--seed"}``), else
    ``--`` and the name with dashes (``--n-states``)."""
    return (flags or {}).get(p.name, "--" + p.name.replace("_", "-"))


def param_type(p: Param) -> Callable[[str], Any]:
    """An argparse ``type`` for a number parameter: :func:`number_type` of its range and rule."""
    if p.kind == "str":
        raise ValueError(f"{p.name}: a parameter with choices takes argparse's choices, not a type")
    return number_type(p.interval, p.rule)


def number_type(interval: Interval, rule: Callable[[Any], str | None] | None = None) -> Callable[[str], Any]:
    """An argparse ``type``: the text as an int or float (``interval.kind``) within
    ``interval`` and by ``rule`` (a problem or None), else an ``ArgumentTypeError`` naming the
    range or the rule (argparse prefixes the flag)."""
    parse, spelling = (int, INTEGER) if interval.kind == "int" else (float, NUMBER)

    def check(text: str):
        v = parse(text) if spelling.fullmatch(text) else None
        if v is None or not interval.holds(v):
            raise argparse.ArgumentTypeError(f"expected {interval.describe()}, got {text!r}")
        problem = rule and rule(v)
        if problem:
            raise argparse.ArgumentTypeError(f"{text}: {problem}")
        return v

    check.__name__ = interval.kind  # argparse names the type in some messages
    return check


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
