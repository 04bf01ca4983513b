"""Running the app under uvicorn with the timeouts an exposed service needs.

uvicorn's HTTP/1.1 protocol (h11) waits for a request's headers and body as long as
the client keeps the connection open, so a client that half-sends requests can hold
connections indefinitely. :class:`TimedH11Protocol` closes a connection whose request
(headers and body) has not fully arrived within ``request_read_timeout`` s of its first
byte or of the connection's start; keep-alive idling is uvicorn's ``timeout_keep_alive``.
"""

from __future__ import annotations

import asyncio

import h11
import uvicorn
from uvicorn.protocols.http.h11_impl import H11Protocol

__all__ = ["GRACEFUL_SHUTDOWN", "MAX_HEADER_BYTES", "TimedH11Protocol", "run"]

MAX_HEADER_BYTES = 64 * 1024
"""Largest request head (request line and headers), bytes (h11's incomplete-event limit)."""
GRACEFUL_SHUTDOWN = 2
"""Seconds uvicorn waits for open requests on SIGTERM before closing them."""


class TimedH11Protocol(H11Protocol):
    """h11 protocol whose requests must arrive whole within ``read_timeout`` s."""

    read_timeout = 10.0

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        self._read_timer: asyncio.TimerHandle | None = None
        self._arm()

    def _arm(self) -> None:
        if self._read_timer is None:
            self._read_timer = self.loop.call_later(self.read_timeout, self._read_timed_out)

    def _disarm(self) -> None:
        if self._read_timer is not None:
            self._read_timer.cancel()
            self._read_timer = None

    def _read_timed_out(self) -> None:
        self._read_timer = None
        if self.conn.their_state in (h11.IDLE, h11.SEND_BODY) and not self.transport.is_closing():
            self.logger.info("closing a connection whose request did not arrive within %g s", self.read_timeout)
            self.transport.close()

    def data_received(self, data: bytes) -> None:
        super().data_received(data)
        if self.conn.their_state in (h11.IDLE, h11.SEND_BODY) and data:
            self._arm()  # a request (or the next on this connection) is under way
        else:
            self._disarm()

    def connection_lost(self, exc: Exception | None) -> None:
        self._disarm()
        super().connection_lost(exc)


def run(app, settings, log_level: str = "info") -> None:
    """uvicorn for ``settings`` (host, port, request_read_timeout) with a bounded request head,
    keep-alive of 5 s and a graceful shutdown of at most ``GRACEFUL_SHUTDOWN`` s."""
    protocol = type("TimedH11Protocol", (TimedH11Protocol,), {"read_timeout": settings.request_read_timeout})
    uvicorn.run(app, host=settings.host, port=settings.port, log_level=log_level, http=protocol,
                h11_max_incomplete_event_size=MAX_HEADER_BYTES, timeout_keep_alive=5,
                timeout_graceful_shutdown=GRACEFUL_SHUTDOWN)
