"""What the ``robohow`` commands share: exit codes, messages on standard error, and the
handling of interrupts."""
from __future__ import annotations

import functools
import sys

#: 0 success or feasible; 1 the task failed or is not feasible; 2 bad input; 3 a bug
EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERNAL = 0, 1, 2, 3
#: interrupted by SIGINT (Ctrl-C) or SIGTERM: 128 + the signal's number, as a shell says
EXIT_SIGINT, EXIT_SIGTERM = 130, 143
#: a run interrupted by either: it stops where it is and writes what it recorded
EXIT_INTERRUPTED = EXIT_SIGINT


class CommandError(Exception):
    """Bad input: the command prints the message and exits 2."""


def err(msg: str) -> None:
    print(f"robohow: {msg}", file=sys.stderr, flush=True)


def report_program_errors(exc, file) -> None:
    """A :class:`controller.language.ProgramError`, one line per error; file-level errors
    already name the file."""
    for path, msg in exc.errors:
        err(f"{file}: {path}: {msg}" if path else msg)


class Terminated(BaseException):
    """SIGTERM, raised in the main thread as KeyboardInterrupt is for SIGINT (a
    BaseException, so that ``except Exception`` does not swallow it): ``finally`` blocks
    and the HermiT run's clean-up (the JVM killed, temporary files removed) happen."""


def _terminate(signum, frame) -> None:
    raise Terminated()


def interruptible(command):
    """Run a command so that SIGINT (Ctrl-C) and SIGTERM end it with one line on standard
    error and exit 130 / 143, no traceback.  Every change of the user layer is atomic
    (a complete file or none, see :mod:`ontology.extension`), and the HermiT JVM and its
    input die with the command (:mod:`ontology.kb`), so nothing is left half done."""
    @functools.wraps(command)
    def run(args) -> int:
        import signal
        import threading

        in_main = threading.current_thread() is threading.main_thread()
        previous = signal.signal(signal.SIGTERM, _terminate) if in_main else None
        try:
            return command(args)
        except KeyboardInterrupt:
            err("interrupted (SIGINT)")
            return EXIT_SIGINT
        except Terminated:
            err("terminated (SIGTERM)")
            return EXIT_SIGTERM
        finally:
            if in_main:
                signal.signal(signal.SIGTERM, previous)

    return run
