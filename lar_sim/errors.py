"""One exception root for the project, so callers can catch every lar_sim failure at once."""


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
