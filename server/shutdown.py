"""Noticing that the host server is shutting down, before it waits for open connections.

uvicorn (like most ASGI servers) runs the app's lifespan shutdown only after every open
connection has closed, and a live frame stream stays open until its job ends. So the
app chains its own handler in front of the server's SIGINT/SIGTERM handlers: streams end
and jobs stop at the signal, then the server's graceful shutdown proceeds as usual.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Callable, Iterator

__all__ = ["on_exit_signals"]

EXIT_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def on_exit_signals(callback: Callable[[], None]) -> Iterator[None]:
    """Call ``callback()`` (quick, no locks) on SIGINT/SIGTERM, then the handler installed
    before. Outside the main thread (e.g. a test client) signals are not ours: no-op."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.getsignal(sig) for sig in EXIT_SIGNALS}

    def handle(sig, frame):
        callback()
        before = previous[sig]
        if callable(before):
            before(sig, frame)
        elif before == signal.SIG_DFL:
            signal.signal(sig, signal.SIG_DFL)
            signal.raise_signal(sig)

    for sig in EXIT_SIGNALS:
        signal.signal(sig, handle)
    try:
        yield
    finally:
        for sig, before in previous.items():
            if signal.getsignal(sig) is handle:
                signal.signal(sig, before)
