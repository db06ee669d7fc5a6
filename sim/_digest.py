"""The digest of the simulator's sources, without numba: the key of its compiled-kernel cache.

``sim._jit`` adds it to every kernel's cache stamp; ``sim.compile`` reads it to tell a warm
cache from a cold one without importing numba (so a command can say it is about to compile).
"""

from __future__ import annotations

import hashlib
import importlib.util
from collections.abc import Iterable
from functools import cache
from pathlib import Path


def tree_digest(roots: Iterable[Path]) -> str:
    """sha256 over the relative path and bytes of every ``.py`` file under ``roots``, in sorted order."""
    h = hashlib.sha256()
    for root in roots:
        for path in sorted(root.rglob("*.py")):
            h.update(f"{root.name}/{path.relative_to(root).as_posix()}\0".encode())
            h.update(path.read_bytes())
            h.update(b"\0")
    return h.hexdigest()


def source_roots() -> tuple[Path, ...]:
    """The package directories whose sources compiled sim code can depend on: sim/ and hushtune/."""
    spec = importlib.util.find_spec("hushtune")
    if spec is None or spec.origin is None:
        raise ImportError("hushtune is not importable; sim depends on its shared names")
    return Path(__file__).resolve().parent, Path(spec.origin).resolve().parent


@cache
def source_digest() -> str:
    """The digest of :func:`source_roots`, computed once per process (at the first decoration)."""
    return tree_digest(source_roots())
