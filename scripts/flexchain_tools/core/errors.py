"""Errors that the command line reports as one clear line instead of a traceback."""


class UserError(Exception):
    """A problem with what the user asked for or gave: bad options, files or requests."""


class Pending(Exception):
    """A command handed its work to a batch system and returns before the results exist; the
    message says what was submitted and how to collect it."""
