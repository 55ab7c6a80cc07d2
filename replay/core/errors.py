"""Errors that mean "the user's input is wrong": the CLI prints them in one line, exit 2."""


class LogError(Exception):
    """A log that cannot be read: the message names the file and the problem."""


class ConfigError(ValueError):
    """A bad preset name, key or value: the message says which."""
