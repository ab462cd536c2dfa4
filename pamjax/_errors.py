"""Exceptions that the CLI turns into exit codes (docs/architecture.md, `cli/_common.exit_code`)."""


class InputError(ValueError):
    """Bad input or usage: the CLI prints the message on one line and exits with code 2."""


class RunFailed(RuntimeError):
    """A run that failed or was aborted (fault, disconnect, safety trip): exit code 1."""
