"""Process names for leases and claims, and whether the process behind a name is gone.

Schedulers and flight dispatchers record who holds a study lease or a flight claim by a
name ``host:pid:random`` (`process_name`). A holder that crashed (SIGKILL, OOM, power cut)
never releases what it held; waiting for its lease or heartbeat to expire costs up to the
TTL on every restart. `is_gone` recognizes, from the name alone, a holder that ran on THIS
host and no longer exists, so a successor takes over at once:

- the pid no longer runs (or is a zombie), or
- the pid is this very process but the name was not made here: an earlier process with the
  same pid, e.g. pid 1 of a restarted container.

Names of other hosts, and names given by hand (``--name sched-0``), are never judged gone:
for them the TTL still decides. The takeover stays a compare-and-set on the name that was
read, so nothing here can make two holders win; a wrong verdict (another pid namespace
with the same host name) would only cost the live holder its lease, which its fencing notices.
"""

from __future__ import annotations

import os
import socket
import threading
import uuid

_made_here: set[str] = set()
_lock = threading.Lock()


def process_name() -> str:
    """A fresh name ``host:pid:random`` for a lease holder or claimant of this process."""
    name = f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:8]}"
    with _lock:
        _made_here.add(name)
    return name


def _pid_runs(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # it exists, under another user
    except OSError:
        return True  # cannot tell: assume alive
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            # The state follows the parenthesized command name: "pid (comm) S ...".
            state = fh.read().rsplit(b")", 1)[1].split()[0]
        return state not in (b"Z", b"X")
    except (OSError, IndexError):
        return True  # no /proc (not Linux): the signal probe said it exists


def is_gone(name: str | None) -> bool:
    """True if ``name`` (from `process_name`) belongs to a process of this host that no longer runs."""
    if not name:
        return False
    parts = name.split(":")
    if len(parts) != 3 or not parts[1].isdigit() or parts[0] != socket.gethostname():
        return False
    pid = int(parts[1])
    if pid == os.getpid():
        with _lock:
            return name not in _made_here
    return not _pid_runs(pid)
