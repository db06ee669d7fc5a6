"""The numba decorator of sim/: machine code cached on disk, keyed on every source it can reach.

Numba's disk cache (``cache=True``) keys a function on its own source file only, yet the
machine code of every njit function it calls, from any module, is compiled into it. An
edit of such a callee (a helper moved to a new module, an index renumbered in
``sim._layout``) would then load the stale compiled kernel without an error.

``njit`` keeps numba's own cache locations (``NUMBA_CACHE_DIR``, else ``__pycache__``
next to the source, else the user-wide cache) and adds to each function's source stamp
one digest of every ``.py`` file under ``sim/`` and of ``hushtune/``, the only other
first-party package ``sim/`` imports (its shared names). Any edit there changes the
digest: every sim kernel misses its cache once and is compiled again. Nothing is
deleted, so processes running other checkouts or versions never load each other's code.

Contract: every njit function of ``sim/`` is decorated with this ``njit`` (tested).

Notes:
    The custom stamp rides on numba's cache classes (``numba.core.caching``) and the
    dispatcher's ``_cache`` slot; ``tests/sim/test_jit.py`` fails if a numba upgrade
    changes either.
"""

from __future__ import annotations

import pickle
from collections.abc import Callable
from typing import Any, Literal, TypeVar, cast, overload

import numba as nb
from numba.core.caching import (
    CompileResultCacheImpl,
    FunctionCache,
    InTreeCacheLocator,
    UserProvidedCacheLocator,
    UserWideCacheLocator,
)
from numba.core.dispatcher import Dispatcher

from sim._digest import source_digest, source_roots, tree_digest

_F = TypeVar("_F", bound=Callable[..., Any])
__all__ = ["njit", "source_digest", "source_roots", "tree_digest"]


class _TreeStamp:
    """Locator mixin: a function's source stamp is numba's (its own file) plus the tree digest."""

    def get_source_stamp(self) -> tuple[Any, str]:
        return super().get_source_stamp(), source_digest()  # type: ignore[misc]


class _UserProvidedLocator(_TreeStamp, UserProvidedCacheLocator):  # type: ignore[misc]
    """``NUMBA_CACHE_DIR``, when set."""


class _InTreeLocator(_TreeStamp, InTreeCacheLocator):  # type: ignore[misc]
    """``__pycache__`` beside the source, when writable."""


class _UserWideLocator(_TreeStamp, UserWideCacheLocator):  # type: ignore[misc]
    """The user-wide numba cache, for a read-only install."""


class _CacheImpl(CompileResultCacheImpl):  # type: ignore[misc]
    # numba declares this on the base without ClassVar; a class attribute all the same
    _locator_classes: list[type[object]] = [_UserProvidedLocator, _InTreeLocator, _UserWideLocator]  # noqa: RUF012


class _TreeCache(FunctionCache):  # type: ignore[misc]
    """numba's function cache with the tree-digest stamp."""

    _impl_class = _CacheImpl

    def load_overload(self, sig: Any, target_context: Any) -> Any:
        """The cached compile result, or None; an index that other sources wrote and that no
        longer unpickles (its signatures name a type since deleted) is emptied, not fatal."""
        try:
            return super().load_overload(sig, target_context)
        except (AttributeError, ImportError, pickle.UnpicklingError):
            # NOTE: numba unpickles the whole index before comparing its stamp; the code is then
            # compiled from the current sources, as for any other miss
            self.flush()
            return None


@overload
def njit(fn: _F, /) -> _F: ...


@overload
def njit(*, parallel: bool = False, fastmath: bool | set[str] = False,
         inline: Literal["never", "always"] = "never") -> Callable[[_F], _F]: ...


def njit(fn: _F | None = None, /, *, parallel: bool = False, fastmath: bool | set[str] = False,
         inline: Literal["never", "always"] = "never") -> _F | Callable[[_F], _F]:
    """``numba.njit(cache=True, ...)`` with the cache keyed on the whole source tree.

    Use as ``@njit`` or ``@njit(parallel=True)``. Under ``NUMBA_DISABLE_JIT=1`` numba returns
    the plain Python function, which is returned unchanged.

    Args:
        fn: the function (when used without parentheses).
        parallel: numba's ``parallel`` option (``prange`` loops).
        fastmath: numba's ``fastmath`` flags; leave off where NaN and inf must be seen.
        inline: numba's ``inline``; ``"always"`` inlines the function into its callers at numba's
            IR level (for small per-step stages that take many arrays, where a call would copy
            every array struct and touch its reference count).
    """

    def decorate(f: _F) -> _F:
        disp = nb.njit(cache=True, parallel=parallel, fastmath=fastmath, inline=inline)(f)
        if isinstance(disp, Dispatcher):
            # NOTE: numba has no public hook for the cache class; enable_caching() sets this slot
            disp._cache = _TreeCache(disp.py_func)  # type: ignore[attr-defined]
        return cast(_F, disp)  # a dispatcher is called like the function it compiles

    return decorate(fn) if fn is not None else decorate
