"""The exceptions the granflow HTTP client raises: one tree, each carrying request and response."""

from __future__ import annotations

import httpx

__all__ = [
    "ApiError",
    "BadRequestError",
    "ClientError",
    "ConflictError",
    "EpisodeEndedError",
    "GranflowConnectionError",
    "JobFailedError",
    "LimitExceededError",
    "NotFoundError",
    "ServerError",
    "SessionStateUnknownError",
    "UnauthorizedError",
    "error_for_response",
]


class ClientError(Exception):
    """Base of every client error; ``request`` and ``response`` are the httpx objects (or None)."""

    def __init__(
        self,
        message: str,
        *,
        request: httpx.Request | None = None,
        response: httpx.Response | None = None,
    ):
        super().__init__(message)
        self.request = request
        self.response = response


class GranflowConnectionError(ClientError):
    """The server could not be reached or the connection broke."""


class ApiError(ClientError):
    """The server answered with an error status; ``status_code`` and ``detail`` say why."""

    def __init__(self, message: str, *, request: httpx.Request, response: httpx.Response, detail=None):
        super().__init__(message, request=request, response=response)
        self.status_code = response.status_code
        self.detail = detail


class BadRequestError(ApiError):
    """400/422: the request was invalid; ``detail`` names the field or limit."""


class UnauthorizedError(ApiError):
    """401: missing or wrong API token."""


class NotFoundError(ApiError):
    """404: no such job, sweep, session or preset."""


class ConflictError(ApiError):
    """409: not possible in the resource's state (e.g. downloading a running job)."""


class EpisodeEndedError(ConflictError, RuntimeError):
    """409 to a session step: the episode has ended (terminated or at t_end); reset the env.

    A RuntimeError too, as the local env raises for the same step."""


class LimitExceededError(ApiError):
    """429: a server limit on queued jobs or open sessions is reached."""


class ServerError(ApiError):
    """5xx: the server failed."""


class JobFailedError(ClientError):
    """A waited-for job ended failed, cancelled or interrupted; ``status`` is its last status."""

    def __init__(self, message: str, *, status, request=None, response=None):
        super().__init__(message, request=request, response=response)
        self.status = status


class SessionStateUnknownError(ClientError):
    """A session step got no answer (timeout, lost connection) even when retried: the
    server may have taken it, so the env's state is unknown until it is reset."""


_BY_STATUS = {
    400: BadRequestError,
    401: UnauthorizedError,
    404: NotFoundError,
    409: ConflictError,
    422: BadRequestError,
    429: LimitExceededError,
}


def error_for_response(response: httpx.Response) -> ApiError:
    """The exception for an error response, with the server's ``detail`` in its message."""
    try:
        detail = response.json().get("detail")
    except (ValueError, AttributeError):
        detail = response.text[:500]
    cls = _BY_STATUS.get(response.status_code, ServerError if response.status_code >= 500 else ApiError)
    message = f"{response.request.method} {response.request.url.path} -> {response.status_code}: {detail}"
    return cls(message, request=response.request, response=response, detail=detail)
