"""User-facing errors.

Anything the user can fix (bad configuration, bad input file, impossible
request) raises a subclass of :class:`FemAppError` with a one-line message that
names the problem and the fix. The command line prints ``fem-app: error: <msg>``
and exits with status 2, without a traceback. Everything else is a bug and keeps
its traceback.
"""


class FemAppError(Exception):
    """Base class of errors caused by user input; the message is shown as is."""


class ConfigError(FemAppError):
    """A configuration key is unknown or has an invalid value."""


class InputFileError(FemAppError):
    """An input file is missing or malformed."""


class InfeasibleError(FemAppError):
    """The request cannot be satisfied (e.g. a volume fraction that cannot be reached)."""
