"""One family for hushtune's expected failures, with a single root (as ``optuna.exceptions``).

A bad input raises :class:`FieldError` carrying the path of the offending field (``"budget.
max_evaluations"``, ``"settings.population"``) and the reason, so that the API answers 422 naming
that field and the CLI prints one line, without parsing a message back into its parts.
``FieldError`` is a ``ValueError``, so code that guards against bad values keeps working.
Expected outcomes (a crashed flight, a failed trial) are values, never exceptions.
"""

from __future__ import annotations


class HushtuneError(Exception):
    """Root of every error hushtune raises on purpose."""


class FieldError(HushtuneError, ValueError):
    """An input field has a value that cannot be used.

    Args:
        field: dotted path of the field in the caller's own terms (e.g. ``"mission.waypoints"``).
        reason: why it was refused, for a person.
    """

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"{field}: {reason}" if field else reason)
        self.field = field
        self.reason = reason

    def within(self, prefix: str) -> FieldError:
        """The same error with its field nested under ``prefix`` (``"mission"``, ``"x"``: ``"mission.x"``)."""
        if not prefix:
            return self
        return FieldError(f"{prefix}.{self.field}" if self.field else prefix, self.reason)


class NotFoundError(HushtuneError, LookupError):
    """A named or numbered object does not exist."""


class ConflictError(HushtuneError):
    """The request is valid but conflicts with the current state (e.g. an illegal transition)."""


class QuotaExceeded(HushtuneError):
    """The caller is at one of its limits (unfinished studies, evaluations); retry once work ends.

    Args:
        what: what is limited, in the plural (``"unfinished studies"``).
        current: how many the caller has now.
        requested: how many the refused request would add.
        limit: the most allowed.
    """

    def __init__(self, what: str, current: int, requested: int, limit: int) -> None:
        adds = "" if requested == 1 else f"; this request adds {requested}"
        super().__init__(f"this key already has {current} {what} (limit {limit}{adds})")
        self.what = what
        self.current = current
        self.requested = requested
        self.limit = limit
