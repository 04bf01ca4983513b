"""Bearer-token protection: with ``GRANFLOW_API_TOKEN`` set, requests must carry the token.

An empty token is refused when the app is made (:func:`check_token_setting`), so "no
token" always means no authentication.
"""

from __future__ import annotations

import secrets
from typing import Annotated

from fastapi import Depends, HTTPException, Request, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from pydantic import SecretStr

__all__ = ["bearer_of", "check_token_setting", "require_token", "token_accepted", "unauthorized"]

_bearer = HTTPBearer(auto_error=False, description="the server's GRANFLOW_API_TOKEN")


def check_token_setting(token: SecretStr | None) -> None:
    """ValueError for a set but empty (or blank) token."""
    if token is not None and not token.get_secret_value().strip():
        raise ValueError("GRANFLOW_API_TOKEN is set but empty; unset it to serve without "
                         "authentication, or set it to a secret")


def token_accepted(request: Request, given: str | None) -> bool:
    """Whether ``given`` is the configured token (always true without one), in constant time."""
    token = request.app.state.settings.api_token
    if token is None:
        return True
    return secrets.compare_digest((given or "").encode(), token.get_secret_value().encode())


def unauthorized() -> HTTPException:
    return HTTPException(
        status.HTTP_401_UNAUTHORIZED,
        "missing or wrong bearer token",
        headers={"WWW-Authenticate": "Bearer"},
    )


def bearer_of(request: Request) -> str | None:
    """The bearer token a request carries, or None."""
    scheme, _, credentials = request.headers.get("authorization", "").partition(" ")
    return credentials.strip() if scheme.lower() == "bearer" else None


def require_token(
    request: Request,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> None:
    """401 unless the request carries the configured token."""
    if not token_accepted(request, credentials.credentials if credentials is not None else None):
        raise unauthorized()
