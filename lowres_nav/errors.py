"""Exception hierarchy. Each class also subclasses the matching builtin, so
callers may catch either ``ConfigError`` or ``ValueError``."""


class LowresNavError(Exception):
    """Base class of every error this package raises on purpose."""


class ConfigError(LowresNavError, ValueError):
    """A configuration file or value is invalid; the message names the key."""


class InputError(LowresNavError, ValueError):
    """Input data (a path, a frame, a times file) cannot be used."""


class UsageError(LowresNavError):
    """A command line cannot be carried out; the message says why."""
