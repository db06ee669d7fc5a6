"""Request dependencies as named types, so a handler's signature says what it needs.

- `StoreDep`: the database handle (`services.store.db.Store`); service functions open their own
  unit of work with it, so a handler never commits half a change.
- `SettingsDep`: the API settings.
- `ReadKey`, `WriteKey`, `AdminKey`: the authenticated caller with that scope (401 without a valid
  key, 403 without the scope). `ReadKey` is `None` for anonymous callers when public read is on.
- `OwnedStudy`, `OwnedCampaign`, `OwnedController`: the resource of the path, loaded (404 if
  missing) and checked to belong to the caller or the caller to be an admin (403 otherwise).
"""

from __future__ import annotations

import datetime as dt
import threading
import time
from dataclasses import dataclass
from typing import Annotated, Any

from fastapi import Depends, Path, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy import select

from api import keys
from api.errors import Forbidden, NotFound, Unauthorized
from api.settings import ApiSettings
from services.store.db import Store
from services.store.models import ApiKey, Campaign, Controller, Study


@dataclass(frozen=True)
class Principal:
    """The caller: the API key that authenticated the request."""

    key_id: int
    name: str
    scopes: tuple[str, ...]

    @property
    def is_admin(self) -> bool:
        return "admin" in self.scopes

    def owns(self, owner_key_id: int | None) -> bool:
        """Whether this key may change a resource owned by `owner_key_id` (admins may change all)."""
        return self.is_admin or (owner_key_id is not None and owner_key_id == self.key_id)


def get_store(request: Request) -> Store:
    return request.app.state.store


def get_settings(request: Request) -> ApiSettings:
    return request.app.state.settings


StoreDep = Annotated[Store, Depends(get_store)]
SettingsDep = Annotated[ApiSettings, Depends(get_settings)]

_bearer = HTTPBearer(auto_error=False, description="An API key made with `hushtune apikey create`.")
_LAST_USED_EVERY_S = 60.0
_last_used: dict[int, float] = {}
_last_used_lock = threading.Lock()


def _touch(store: Store, key_id: int) -> None:
    """Record `last_used_at`, at most once a minute per key (a write per request would serialize reads)."""
    now = time.monotonic()
    with _last_used_lock:
        if now - _last_used.get(key_id, -1e18) < _LAST_USED_EVERY_S:
            return
        _last_used[key_id] = now
    try:
        with store.transaction(write=True) as session:
            row = session.get(ApiKey, key_id)
            if row is not None:
                row.last_used_at = dt.datetime.now(dt.UTC)
    except Exception:
        pass


def authenticate(store: Store, token: str) -> Principal:
    """Find the key for a presented token, in constant time per candidate.

    Raises:
        Unauthorized: malformed, unknown or revoked key.
    """
    prefix = keys.parse_prefix(token)
    rows: list[Any] = []
    if prefix is not None:
        with store.transaction() as session:
            rows = list(
                session.execute(
                    select(ApiKey.id, ApiKey.name, ApiKey.key_hash, ApiKey.scopes, ApiKey.revoked_at).where(
                        ApiKey.prefix == prefix
                    )
                )
            )
    match = None
    for row in rows or [None]:
        # Always hash and compare once, even on a miss, so timing does not reveal the prefix.
        if keys.verify(token, row.key_hash if row is not None else None):
            match = row
    if match is None or match.revoked_at is not None:
        raise Unauthorized("invalid or revoked API key")
    _touch(store, match.id)
    return Principal(key_id=match.id, name=match.name, scopes=tuple(match.scopes or ()))


def _principal(
    request: Request, credentials: HTTPAuthorizationCredentials | None, needed: str
) -> Principal | None:
    settings: ApiSettings = request.app.state.settings
    if credentials is None or credentials.scheme.lower() != "bearer" or not credentials.credentials:
        if needed == "read" and settings.api_public_read:
            return None
        raise Unauthorized()
    principal = authenticate(request.app.state.store, credentials.credentials)
    if not keys.has_scope(principal.scopes, needed):
        raise Forbidden(f"this API key lacks the {needed!r} scope")
    return principal


def require_read(
    request: Request, credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]
) -> Principal | None:
    return _principal(request, credentials, "read")


def require_write(
    request: Request, credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]
) -> Principal:
    principal = _principal(request, credentials, "write")
    assert principal is not None
    return principal


def require_admin(
    request: Request, credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]
) -> Principal:
    principal = _principal(request, credentials, "admin")
    assert principal is not None
    return principal


ReadKey = Annotated[Principal | None, Depends(require_read)]
WriteKey = Annotated[Principal, Depends(require_write)]
AdminKey = Annotated[Principal, Depends(require_admin)]

# Ids are positive and fit the columns; anything else is a 422 naming the path parameter.
StudyId = Annotated[int, Path(ge=1, le=2**31 - 1, description="Study id.")]
TrialId = Annotated[int, Path(ge=1, le=2**63 - 1, description="Trial id.")]
CampaignId = Annotated[int, Path(ge=1, le=2**31 - 1, description="Campaign id.")]
ControllerId = Annotated[int, Path(ge=1, le=2**31 - 1, description="Controller id.")]
EvaluationId = Annotated[int, Path(ge=1, le=2**31 - 1, description="Controller evaluation id.")]


def _owned(store: Store, model: type, ident: int, principal: Principal, what: str) -> Any:
    with store.transaction() as session:
        row = session.get(model, ident)
    if row is None:
        raise NotFound(f"{what} {ident} not found")
    if not principal.owns(row.owner_key_id):
        raise Forbidden(f"{what} {ident} belongs to another API key")
    return row


def owned_study(store: StoreDep, principal: WriteKey, study_id: StudyId) -> Study:
    return _owned(store, Study, study_id, principal, "study")


def owned_campaign(store: StoreDep, principal: WriteKey, campaign_id: CampaignId) -> Campaign:
    return _owned(store, Campaign, campaign_id, principal, "campaign")


def owned_controller(store: StoreDep, principal: WriteKey, controller_id: ControllerId) -> Controller:
    return _owned(store, Controller, controller_id, principal, "controller")


OwnedStudy = Annotated[Study, Depends(owned_study)]
OwnedCampaign = Annotated[Campaign, Depends(owned_campaign)]
OwnedController = Annotated[Controller, Depends(owned_controller)]
