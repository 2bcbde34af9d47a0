"""The errors drake_coop raises on bad input and on failed runs; each message names its source."""

from numpy.linalg import LinAlgError


class ConfigError(ValueError):
    """A configuration value is malformed or out of its allowed range; the message names it."""


class NonFiniteSignalError(RuntimeError):
    """A signal became NaN or infinite during a run; the message names the system and the time."""


class TorqueLimitError(RuntimeError):
    """A controller demanded torque beyond an arm's limit for longer than allowed."""


class OrientationErrorTooLarge(LinAlgError):
    """An angle/axis error left the range where ξ and L of eqs. (8)–(9) serve (L: singular at 90°).

    A ``numpy.linalg.LinAlgError``: the message names the stage, the time and the angle.
    """


class OutputError(OSError):
    """A run's results could not be written where asked (a full disk, a failing figure...); the
    message names the rescue folder they were saved in instead, and the original error;
    :attr:`rescued` is that folder (None when they could not be saved anywhere)."""

    rescued = None  #: the rescue folder (a ``pathlib.Path``), or None
