"""Errors the CLI turns into exit codes."""


class UsageError(Exception):
    """Bad input from the user: printed as one line on stderr, exit code 2."""


EXIT_OK = 0
EXIT_USAGE = 2
EXIT_NO_PATH = 3
