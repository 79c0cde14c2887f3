"""Errors that reach users as one-line messages (exit status 2 on the command line).

Every problem a user can fix (a file, a key, an argument, a value outside its domain) raises an
:class:`SfuqError`. The command line prints those on one line; any other exception is a bug in
sfuq and is reported as one (``--debug`` shows the traceback of either).
"""


class SfuqError(Exception):
    """A problem with user input (a file, a key, an argument) that the user can fix.

    The message names the file, the key and what is wrong; the command line prints it on one
    line and exits with status 2 (``--debug`` shows the traceback).
    """


class DomainError(SfuqError, ValueError):
    """A value outside its allowed domain, or an argument that is not one of its choices.

    Still a :class:`ValueError`, so callers that catch that keep working. The message names the
    argument or parameter, the allowed range or choices, and what was given.
    """


class InputFileError(SfuqError, ValueError):
    """A prior, study or results file that cannot be used, with the file and key named."""

    def __init__(self, path, key, problem):
        self.path = str(path)
        self.key = key
        self.problem = problem
        where = f"{self.path}: {key}: " if key else f"{self.path}: "
        super().__init__(where + problem)

