"""Graceful shutdown of the long-running commands on SIGTERM and SIGINT, within a grace period.

``serve``, ``scheduler``, ``tune`` and ``worker`` share one rule (README, "Stopping"):

- the first SIGTERM or SIGINT asks the command to stop: running work is finished or handed
  back (study leases released, flights queued again, pools stopped), and it exits 0;
- if it has not exited ``grace`` seconds after that signal (``--grace``, or
  ``HUSHTUNE_SHUTDOWN_GRACE_S``, default `DEFAULT_GRACE_S`), or a second signal arrives, it
  exits at once with status 1 after stopping its pool processes. Nothing is lost then
  either: every write is a transaction, and a successor takes over a gone holder's leases
  and claims at once (``services.liveness``).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

from services.cli import CliError

DEFAULT_GRACE_S = 8.0
"""Default grace period [s]: below the 10 s that docker and systemd wait before SIGKILL."""
GRACE_ENV = "HUSHTUNE_SHUTDOWN_GRACE_S"
FORCED_EXIT = 1

log = logging.getLogger("hushtune.shutdown")


def add_grace_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--grace S`` (the shutdown grace period)."""
    parser.add_argument(
        "--grace",
        type=float,
        metavar="S",
        help=f"on SIGTERM/SIGINT, finish or hand back work and exit within S seconds "
        f"(default: {GRACE_ENV} or {DEFAULT_GRACE_S:g})",
    )


def grace_seconds(args: argparse.Namespace) -> float:
    """The grace period from ``--grace``, else the environment, else the default.

    Raises:
        CliError: not a positive number.
    """
    value: Any = getattr(args, "grace", None)
    source = "--grace"
    if value is None:
        raw = os.environ.get(GRACE_ENV, "").strip()
        if not raw:
            return DEFAULT_GRACE_S
        source = GRACE_ENV
        try:
            value = float(raw)
        except ValueError:
            raise CliError(f"{source}: not a number: {raw!r}") from None
    if not value > 0 or value == float("inf"):
        raise CliError(f"{source}: must be a positive number of seconds, got {value:g}")
    return float(value)


class Shutdown:
    """The signal side of a graceful stop: request once, then force after the grace or a second signal.

    Args:
        grace_s: the grace period.
        on_request: called (from the signal handler, so it must only set flags) at the first signal.
        on_force: called before a forced exit (e.g. stop pool processes); must not block long.
    """

    def __init__(
        self,
        grace_s: float,
        on_request: Callable[[], None],
        on_force: Callable[[], None] | None = None,
    ) -> None:
        self.grace_s = grace_s
        self.on_request = on_request
        self.on_force = on_force
        self.signum: int | None = None
        self._timer: threading.Timer | None = None
        self._deadline = 0.0
        self._previous: dict[int, Any] = {}

    @property
    def requested(self) -> bool:
        """Whether a stop signal arrived."""
        return self.signum is not None

    def install(self) -> Shutdown:
        """Handle SIGTERM and SIGINT from now on (main thread only)."""
        for sig in (signal.SIGTERM, signal.SIGINT):
            self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def restore(self) -> None:
        """Put the previous handlers back (the command's cleanup is done).

        After a stop signal the watchdog stays armed, now exiting 0: the cleanup is complete, so
        an interpreter exit that hangs (a stuck non-daemon thread of a library) only costs
        the rest of the grace, never a SIGKILL from the service manager.
        """
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()
        if self._timer is None:
            return
        self._timer.cancel()
        left = self._deadline - time.monotonic()
        self._timer = threading.Timer(max(left, 0.0), self._exit_done)
        self._timer.daemon = True
        self._timer.start()

    @staticmethod
    def _exit_done() -> None:
        log.warning("cleanup done but the process did not exit within the grace; exiting now")
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        os._exit(0)

    def _handle(self, signum: int, frame: Any) -> None:
        if self.signum is not None:
            self.force(f"second signal ({signal.Signals(signum).name})")
            return
        self.signum = signum
        log.info(
            "%s: stopping (work finished or handed back) within %g s; send it again to exit now",
            signal.Signals(signum).name,
            self.grace_s,
        )
        self._deadline = time.monotonic() + self.grace_s
        why = f"grace of {self.grace_s:g} s exceeded"
        self._timer = threading.Timer(self.grace_s, self.force, args=(why,))
        self._timer.daemon = True
        self._timer.start()
        self.on_request()

    def force(self, why: str) -> None:
        """Exit now (status 1), after ``on_force``; what is in flight is re-run by a successor."""
        log.warning("%s: exiting now; work in flight is re-run on the next start", why)
        try:
            if self.on_force is not None:
                self.on_force()
        finally:
            for stream in (sys.stdout, sys.stderr):
                with contextlib.suppress(Exception):
                    stream.flush()
            os._exit(FORCED_EXIT)
