"""The `hushtune` command line.

Each sub-command lives in its own module in this package and exposes
``register(subparsers) -> None``, which adds its parser and sets
``func=handler`` (``handler(args) -> int``). Modules are discovered here, so
adding a command never edits this file.

The CLI is the composition root: it alone may import both ``api`` and the services, and
nothing imports it. Errors of the ``hushtune.errors`` family (a ``FieldError`` naming the bad
field, a missing study, an illegal transition) print one line and exit 2, like ``CliError``; so do
argument errors (``services.cli._args``: every value is checked by its argparse type) and a database
that cannot be opened or reached. Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys
from collections.abc import Sequence

BROKEN_PIPE_EXIT = 141
"""Exit code when stdout's reader went away: 128 + SIGPIPE (13), as the shell reports for ``cat``."""


class CliError(Exception):
    """A user-facing error: printed as one line, exit code 2, no traceback."""


def _one_line(exc: BaseException) -> str:
    return str(exc).splitlines()[0] if str(exc) else type(exc).__name__


def user_error(exc: BaseException) -> str | None:
    """The one-line message of an error the user can fix, or None for a bug (keeps its traceback).

    ``CliError`` and the ``hushtune.errors`` family say what is wrong; a store error or a
    connection failure from SQLAlchemy (a server down, a file that cannot be opened) names the
    database, since the command cannot do anything about it.
    """
    from sqlalchemy.exc import InterfaceError, OperationalError

    from hushtune.errors import HushtuneError
    from services.store import StoreError

    if isinstance(exc, CliError | HushtuneError):
        # A FieldError reads "field: reason"; not-found and conflict errors name their object.
        return _one_line(exc)
    if isinstance(exc, StoreError):
        return f"database: {_one_line(exc)}"
    if isinstance(exc, OperationalError | InterfaceError):
        return f"cannot reach the database: {_one_line(exc.orig or exc)}"
    return None


def _flagged(args: argparse.Namespace, exc: Exception) -> str | None:
    """A FieldError of a spec built from options (``tune``, ``evaluate``), named by its option."""
    from hushtune.errors import FieldError

    if not isinstance(exc, FieldError) or getattr(args, "spec", None):
        return None
    if args.command not in ("tune", "evaluate"):
        return None
    from services.cli._scenario import flag_message

    return flag_message(exc.field, exc.reason)


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser with every discovered sub-command."""
    from services.cli._args import CliParser

    parser = CliParser(prog="hushtune", description="Noise-aware quadrotor PID tuning.")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the `hushtune` console script."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help (0) or an argument error, already printed (2)
        return exc.code if isinstance(exc.code, int) else 2
    func = getattr(args, "func", None)
    if func is None:
        parser.print_help()
        return 2
    try:
        code = int(func(args) or 0)
        sys.stdout.flush()  # a closed pipe surfaces here, not in the interpreter's exit
        return code
    except BrokenPipeError:
        _silence_stdout()
        return BROKEN_PIPE_EXIT
    except Exception as exc:
        message = _flagged(args, exc) or user_error(exc)
        if message is None:
            raise
        print(f"hushtune {args.command}: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"hushtune {args.command}: interrupted", file=sys.stderr)
        return 130


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so the interpreter's final flush does not raise again.

    The recipe of the Python docs ("Note on SIGPIPE", ``signal`` module); a stdout without a file
    descriptor (a test's capture) needs nothing.
    """
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):  # io.UnsupportedOperation is an OSError + ValueError
        pass


if __name__ == "__main__":
    sys.exit(main())
