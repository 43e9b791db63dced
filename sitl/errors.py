"""The one exception type for user errors (bad scenario field, bad argument)."""


class ConfigError(ValueError):
    """A user-supplied value is invalid; the message names the field and says why."""
