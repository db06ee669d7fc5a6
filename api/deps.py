"""Request dependencies as named types, so a handler's signature says what it needs.

- `StoreDep`: the database handle (`services.store.db.Store`); service functions open their own
  unit of work with it, so a handler never commits half a change.
- `SettingsDep`: the API settings.
- `ReadKey`, `WriteKey`, `AdminKey`: the authenticated caller with that scope (401 without a valid
  key, 403 without the scope). `ReadKey` is `None` for anonymous callers when public read is on.
- `OwnedStudy`, `OwnedCampaign`, `OwnedController`: the resource of the path, loaded (404 if
  missing) and checked to belong to the caller or the caller to be an admin (403 otherwise).
- `AuthFirstRoute`: the route class of every router, so that the key is checked before the body
  is parsed (an unauthenticated malformed request is 401, not 422).
"""

from __future__ import annotations

from collections.abc import Callable, Coroutine
from dataclasses import dataclass
from typing import Annotated, Any

from fastapi import Depends, Path, Request, Response
from fastapi.dependencies.models import Dependant
from fastapi.routing import APIRoute
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from starlette.concurrency import run_in_threadpool

from api.errors import Forbidden, NotFound, Unauthorized
from api.settings import ApiSettings
from hushtune.limits import INT32_MAX, INT64_MAX
from services import keys
from services.store import queries
from services.store.db import Store
from services.store.models import Campaign, Controller, Study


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


def authenticate(store: Store, token: str) -> Principal:
    """The key of a presented token (``services.keys.authenticate``).

    Raises:
        Unauthorized: malformed, unknown or revoked key.
    """
    found = keys.authenticate(store, token)
    if found is None:
        raise Unauthorized("invalid or revoked API key")
    return Principal(key_id=found.key_id, name=found.name, scopes=found.scopes)


def identify(request: Request, credentials: HTTPAuthorizationCredentials | None) -> Principal | None:
    """The caller of this request: its key's `Principal`, or None for a request without a bearer key.

    Authenticated once per request (the result is kept in the request state), however many
    dependencies ask.

    Raises:
        Unauthorized: a bearer key that is malformed, unknown or revoked.
    """
    state = request.state
    if not hasattr(state, "principal"):
        if credentials is None or credentials.scheme.lower() != "bearer" or not credentials.credentials:
            state.principal = None
        else:
            state.principal = authenticate(request.app.state.store, credentials.credentials)
    principal: Principal | None = state.principal
    return principal


def authorize(settings: ApiSettings, principal: Principal | None, needed: str) -> Principal | None:
    """`principal` if it may act with scope `needed` (None: an anonymous read under public read).

    Raises:
        Unauthorized: no key, unless `needed` is `read` and public read is on.
        Forbidden: the key lacks the scope.
    """
    if principal is None:
        if needed == "read" and settings.api_public_read:
            return None
        raise Unauthorized()
    if not keys.has_scope(principal.scopes, needed):
        raise Forbidden(f"this API key lacks the {needed!r} scope")
    return principal


def _principal(
    request: Request, credentials: HTTPAuthorizationCredentials | None, needed: str
) -> Principal | None:
    return authorize(request.app.state.settings, identify(request, credentials), needed)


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


_SCOPE_OF: dict[Callable[..., Any], str] = {
    require_read: "read",
    require_write: "write",
    require_admin: "admin",
}
_RANK = {"read": 0, "write": 1, "admin": 2}


def needed_scope(dependant: Dependant) -> str | None:
    """The strongest scope any dependency of a route asks for (None: the route needs no key)."""
    found: list[str] = []
    stack = [dependant]
    while stack:
        d = stack.pop()
        found.extend(scope for call, scope in _SCOPE_OF.items() if d.call is call)
        stack.extend(d.dependencies)
    return max(found, key=_RANK.__getitem__) if found else None


class AuthFirstRoute(APIRoute):
    """A route that checks the caller's key before FastAPI reads and validates the body.

    FastAPI parses the JSON body before it resolves any dependency, so a request without a key
    and with a malformed body would get 422 (and a description of the body) instead of 401. This
    route authenticates and checks the strongest scope its dependencies need first, with the same
    rules (public read included); the dependencies then reuse the caller found here.
    """

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        handler = super().get_route_handler()
        needed = needed_scope(self.dependant)
        if needed is None:
            return handler

        async def authenticated(request: Request) -> Response:
            credentials = await _bearer(request)
            await run_in_threadpool(_principal, request, credentials, needed)
            return await handler(request)

        return authenticated


ReadKey = Annotated[Principal | None, Depends(require_read)]
WriteKey = Annotated[Principal, Depends(require_write)]
AdminKey = Annotated[Principal, Depends(require_admin)]

# Ids are positive and fit the columns; anything else is a 422 naming the path parameter.
StudyId = Annotated[int, Path(ge=1, le=INT32_MAX, description="Study id.")]
TrialId = Annotated[int, Path(ge=1, le=INT64_MAX, description="Trial id.")]
CampaignId = Annotated[int, Path(ge=1, le=INT32_MAX, description="Campaign id.")]
ControllerId = Annotated[int, Path(ge=1, le=INT32_MAX, description="Controller id.")]
EvaluationId = Annotated[int, Path(ge=1, le=INT32_MAX, description="Controller evaluation id.")]


def _owned(store: Store, find: Callable[[Any, int], Any], ident: int, principal: Principal, what: str) -> Any:
    with store.transaction() as session:
        row = find(session, ident)
    if row is None:
        raise NotFound(f"{what} {ident} not found")
    if not principal.owns(row.owner_key_id):
        raise Forbidden(f"{what} {ident} belongs to another API key")
    return row


def owned_study(store: StoreDep, principal: WriteKey, study_id: StudyId) -> Study:
    return _owned(store, queries.get_study, study_id, principal, "study")


def owned_campaign(store: StoreDep, principal: WriteKey, campaign_id: CampaignId) -> Campaign:
    return _owned(store, queries.get_campaign, campaign_id, principal, "campaign")


def owned_controller(store: StoreDep, principal: WriteKey, controller_id: ControllerId) -> Controller:
    return _owned(store, queries.get_controller, controller_id, principal, "controller")


OwnedStudy = Annotated[Study, Depends(owned_study)]
OwnedCampaign = Annotated[Campaign, Depends(owned_campaign)]
OwnedController = Annotated[Controller, Depends(owned_controller)]
