"""Browser-facing safety: only allowed ``Host`` names, no foreign ``Origin`` unless configured.

A token-less server on loopback is reachable from any web page the operator opens: a
page on another site can POST to it (a "simple" cross-site request needs no CORS
pre-flight) or, by DNS rebinding, read from it under its own domain. So requests
whose ``Host`` is not in ``allowed_hosts`` get 400, and requests whose ``Origin`` is
neither the server's own nor in ``cors_origins`` get 403. Request bodies must be JSON
(``Content-Type: application/json``, else 415: see :func:`server.deps.json_body`),
which a cross-site form cannot send without a pre-flight.
"""

from __future__ import annotations

from starlette.middleware.cors import CORSMiddleware
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.responses import JSONResponse

__all__ = ["add_web_safety"]


class _OriginCheck:
    """403 for a request with an ``Origin`` that is not the server's own nor allowed."""

    def __init__(self, app, allowed: list[str]):
        self.app = app
        self.allowed = set(allowed)

    async def __call__(self, scope, receive, send):
        if scope["type"] == "http":
            headers = dict(scope["headers"])
            origin = headers.get(b"origin", b"").decode("latin-1")
            host = headers.get(b"host", b"").decode("latin-1")
            own = {f"http://{host}", f"https://{host}"}
            if origin and origin not in own and origin not in self.allowed:
                response = JSONResponse(
                    {"detail": f"cross-origin requests from {origin[:200]!r} are refused; allow an origin "
                               "with the server setting cors_origins (GRANFLOW_CORS_ORIGINS)"},
                    status_code=403)
                return await response(scope, receive, send)
        await self.app(scope, receive, send)


def add_web_safety(app, allowed_hosts: list[str], cors_origins: list[str]) -> None:
    """Install the Origin check, CORS for ``cors_origins`` (if any) and the Host allow-list
    (outermost, so a foreign Host is refused before anything else)."""
    app.add_middleware(_OriginCheck, allowed=cors_origins)
    if cors_origins:
        app.add_middleware(CORSMiddleware, allow_origins=cors_origins, allow_methods=["GET", "POST", "DELETE"],
                           allow_headers=["Authorization", "Content-Type", "Idempotency-Key", "Last-Event-ID"])
    app.add_middleware(TrustedHostMiddleware, allowed_hosts=allowed_hosts)
