"""Exceptions that the CLI turns into exit codes (see DESIGN.md section 4)."""


class InputError(ValueError):
    """Bad input or usage: the CLI prints the message on one line and exits with code 2."""


class RunFailed(RuntimeError):
    """A run that failed or was aborted (fault, disconnect, safety trip): exit code 1."""
