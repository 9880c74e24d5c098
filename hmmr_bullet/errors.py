"""Exceptions with one-line messages; the CLI prints them without a traceback."""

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
