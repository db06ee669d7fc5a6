"""The `hushtune` command line.

Each sub-command lives in its own module in this package and exposes
``register(subparsers) -> None``, which adds its parser and sets
``func=handler`` (``handler(args) -> int``). Modules are discovered here, so
adding a command never edits this file.

The CLI is the composition root: it alone may import both ``api`` and the services, and
nothing imports it. Errors of the ``hushtune.errors`` family (a ``FieldError`` naming the bad
field, a missing study, an illegal transition) print one line and exit 2, like ``CliError``.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections.abc import Sequence


class CliError(Exception):
    """A user-facing error: printed as one line, exit code 2, no traceback."""


def _one_line(exc: BaseException) -> str:
    return str(exc).splitlines()[0] if str(exc) else type(exc).__name__


def build_parser() -> argparse.ArgumentParser:
    """Build the top-level parser with every discovered sub-command."""
    parser = argparse.ArgumentParser(prog="hushtune", description="Noise-aware quadrotor PID tuning.")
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
    args = parser.parse_args(argv)
    func = getattr(args, "func", None)
    if func is None:
        parser.print_help()
        return 2
    from hushtune.errors import HushtuneError

    try:
        return int(func(args) or 0)
    except (CliError, HushtuneError) as exc:
        # A FieldError reads "field: reason"; not-found and conflict errors name their object.
        print(f"hushtune {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"hushtune {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
