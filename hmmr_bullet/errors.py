"""Exceptions with one-line messages; the CLI prints them without a traceback."""

from __future__ import annotations

from pathlib import Path


class HmmrError(ValueError):
    """Base class: bad input, reported to the user as one line."""


class ScenarioError(HmmrError):
    """A scenario file is missing, malformed or out of range."""


class DataError(HmmrError):
    """Demonstrations or start points are unusable (NaN, too short, wrong shape)."""


class ModelError(HmmrError):
    """The model cannot be fitted or used (degenerate covariance, unfitted, unknown method)."""


class NotFittedError(ModelError, AttributeError):
    """A fitted attribute or method of a model that is not fitted yet; also an
    ``AttributeError``, as scikit-learn's, so ``hasattr(model, "n_states_")`` is False."""


NOT_FITTED = "this TrajectoryModel is not fitted yet; call fit() first"


class FitWarning(UserWarning):
    """A fit that ran, on data that do not support it well (a ``UserWarning``: filter it as
    any other; the CLI prints it as a ``note:`` line)."""


class MissingExtraError(ScenarioError):
    """A scenario needs an optional extra (e.g. ``[lasa]``) that is not installed."""


class OutputError(HmmrError):
    """A result file cannot be written (a directory in the way, no permission, disk full)."""


class RobotError(HmmrError):
    """The robot model or a robot command is unusable; the message is one line naming the file/value."""


def shown(v) -> str:
    """``repr(v)``, cut to 60 characters: a message quotes the offending value, not a data set
    or a file."""
    return shown_text(repr(v))


def shown_text(r: str) -> str:
    """``r`` cut to 60 characters, as :func:`shown` cuts a value's repr."""
    return r if len(r) <= 60 else r[:57] + "..."


def cannot_write(path: str | Path, e: OSError) -> OutputError:
    """The one line for an ``OSError`` writing ``path``: its reason, or the file (or the link
    to nothing) standing where a folder of the path must be (the OS says "File exists", "Not a
    directory" or "No such file or directory")."""
    reason = e.strerror or type(e).__name__
    broken = next((p for p in (Path(path), *Path(path).parents) if p.is_symlink() and not p.exists()), None)
    if broken is not None:  # the OS says "No such file or directory" of a folder it cannot make there
        return OutputError(f"{path}: cannot write ({broken} is a broken link, not a folder)")
    if isinstance(e, (FileExistsError, NotADirectoryError)):
        blocker = next((p for p in (Path(path), *Path(path).parents) if p.exists() and not p.is_dir()), None)
        if blocker is not None:
            reason = f"{blocker} is a file, not a folder"
    return OutputError(f"{path}: cannot write ({reason})")
