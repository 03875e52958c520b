"""User-facing errors.

Everything a user can get wrong (a configuration key, a file, an infeasible
geometry) raises a subclass of :class:`PickarmError`.  The command line prints
``pickarm: error: <message>`` on one line and exits with status 2; no traceback.
"""


class PickarmError(Exception):
    """A problem with the user's input, reported in one line, exit status 2."""

    exit_status = 2


class ConfigError(PickarmError):
    """A configuration file or value is missing, malformed or out of range."""


class PlanningError(PickarmError):
    """The configuration is well formed but the motion cannot be planned."""


class TableError(PickarmError):
    """A pulse table does not fit the PLC's types or is not a pickarm table."""
