"""Errors that the command line reports as one clear line instead of a traceback."""


class UserError(Exception):
    """A problem with what the user asked for or gave: bad options, files or requests."""
