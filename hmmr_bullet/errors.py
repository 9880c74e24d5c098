"""Exceptions with one-line messages; the CLI prints them without a traceback."""

import zipfile
import zlib

# what np.load raises on bytes that are not a (complete) .npy / .npz file
NUMPY_UNREADABLE = (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error)


def numpy_load_reason(e: Exception) -> str:
    """Why np.load failed, in a few words: numpy calls bytes it cannot place "pickled data"."""
    return "unknown format" if "pickle" in str(e) else (str(e).splitlines() or [type(e).__name__])[0]


class HmmrError(ValueError):
    """Base class: bad input, reported to the user as one line."""


class ScenarioError(HmmrError):
    """A scenario file is missing, malformed or out of range."""


class DataError(HmmrError):
    """Demonstrations or start points are unusable (NaN, too short, wrong shape)."""


class ModelError(HmmrError):
    """The model cannot be fitted or used (degenerate covariance, unfitted, unknown method)."""


class MissingExtraError(ScenarioError):
    """A scenario needs an optional extra (e.g. ``[lasa]``) that is not installed."""


class OutputError(HmmrError):
    """A result file cannot be written (a directory in the way, no permission, disk full)."""


class RobotError(HmmrError):
    """The robot model or a robot command is unusable; the message is one line naming the file/value."""
