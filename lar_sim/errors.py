"""One exception root for the project, so callers can catch every lar_sim failure at once.

Every subclass of :class:`LarSimError` is a refusal of bad input or a named fault that the
user can act on: the command line turns it into one message and exit status 2. Anything else
that escapes is an internal error (exit 1, traceback behind ``--debug``).
"""


class LarSimError(Exception):
    """Root of every error raised by lar_sim and lar_control."""


class ScenarioError(LarSimError):
    """The scenario YAML is missing, malformed, has an unknown key or a bad value."""


class WorkspaceError(LarSimError):
    """A requested pointing lies outside the telescope's workspace."""


class StaticsError(LarSimError):
    """The statics solver found no equilibrium."""


class SimulationError(LarSimError):
    """The dynamics diverged or produced non-finite values."""


class LogError(LarSimError):
    """An MCAP log is missing, corrupt or not a lar_sim log."""


class OutputError(LarSimError):
    """An output path would overwrite an input or a foreign file, or cannot be written."""


class UsageError(LarSimError):
    """A command-line argument or node parameter is outside what it allows."""
