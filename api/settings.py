"""The API's settings: the process settings (`services.settings.Settings`) plus the HTTP fields.

One object still: :class:`ApiSettings` extends the shared class, so `HUSHTUNE_DATABASE_URL` and the
executor fields mean the same here as in the scheduler, and the API adds its own `HUSHTUNE_API_*`
variables. Secure defaults: bind to 127.0.0.1, no CORS, every read needs a key.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Annotated

from pydantic import Field, field_validator
from pydantic_settings import NoDecode

from services.settings import Settings


class ApiSettings(Settings):
    """HTTP settings (environment variables `HUSHTUNE_<FIELD>`)."""

    host: str = Field("127.0.0.1", description="Bind address of `hushtune serve`.")
    port: int = Field(8000, ge=1, le=65535, description="Bind port of `hushtune serve`.")
    api_public_read: bool = Field(False, description="Allow GET requests without a key.")
    api_cors_origins: Annotated[list[str], NoDecode] = Field(
        default_factory=list, description="Origins allowed by CORS; empty means CORS is off."
    )
    api_max_body_bytes: int = Field(256 * 1024, ge=1024, le=64 * 1024 * 1024, description="Request body cap.")
    api_sse_interval_s: float = Field(1.0, gt=0.0, le=60.0, description="Poll interval of event streams.")
    api_sse_max_s: float = Field(
        3600.0, gt=0.0, description="Longest life of one event stream (clients reconnect)."
    )
    # Quotas: each refusal is 429 with `Retry-After: api_retry_after_s`. Admin keys are exempt from
    # the work quotas (studies, evaluations); the stream quota binds every caller.
    api_max_concurrent_studies_per_key: int = Field(
        100,
        ge=1,
        le=1_000_000,
        description="Unfinished (queued, running, paused) studies one key may own; "
        "a campaign counts all its studies.",
    )
    api_max_unfinished_evaluations_per_key: int = Field(
        50, ge=1, le=1_000_000, description="Queued or running controller evaluations one key may own."
    )
    api_max_streams_per_key: int = Field(
        10,
        ge=1,
        le=10_000,
        description="Open event streams one key (or one anonymous client address) may hold, "
        "per server process.",
    )
    api_retry_after_s: int = Field(
        30, ge=1, le=86_400, description="The `Retry-After` (seconds) of a 429 answer to a quota."
    )

    @field_validator("api_cors_origins", mode="before")
    @classmethod
    def _split_origins(cls, value: object) -> object:
        # The environment gives "a,b" or a JSON list.
        if isinstance(value, str):
            text = value.strip()
            if text.startswith("["):
                import json

                return json.loads(text)
            return [v.strip() for v in text.split(",") if v.strip()]
        return value


@lru_cache(maxsize=1)
def get_api_settings() -> ApiSettings:
    """The process-wide API settings (read once from the environment)."""
    return ApiSettings()
