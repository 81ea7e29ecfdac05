"""What the ``robohow`` commands share: exit codes and messages on standard error."""
from __future__ import annotations

import sys

#: 0 success or feasible; 1 the task failed or is not feasible; 2 bad input; 3 a bug;
#: 130 interrupted (Ctrl-C or SIGTERM: what was done so far is kept)
EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


class CommandError(Exception):
    """Bad input: the command prints the message and exits 2."""


def err(msg: str) -> None:
    print(f"robohow: {msg}", file=sys.stderr, flush=True)


def report_program_errors(exc, file) -> None:
    """A :class:`controller.language.ProgramError`, one line per error; file-level errors
    already name the file."""
    for path, msg in exc.errors:
        err(f"{file}: {path}: {msg}" if path else msg)
