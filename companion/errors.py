"""The one exception type for user errors (bad scenario field, bad argument, infeasible request)."""


class ConfigError(ValueError):
    """A user-supplied value is invalid; the message names the field and says why."""


class InfeasibleError(ValueError):
    """A planning request that no final time can satisfy; the message says why."""
