"""The one exception type for user errors (bad scenario field, bad argument, infeasible request)."""


class ConfigError(ValueError):
    """A user-supplied value is invalid; the message names the field and says why."""


class InfeasibleError(ValueError):
    """A planning request that no final time can satisfy; the message says why."""


class UnflyableStartError(InfeasibleError):
    """The measured state alone already needs more of a motor than its bounds give: no plan
    can start from it (companion/recovery.py levels the vehicle first)."""
