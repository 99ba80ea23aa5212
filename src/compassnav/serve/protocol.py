"""The server's HTTP protocol: uvicorn's h11 protocol with read timeouts.

uvicorn times out a connection only between requests (keep-alive): a socket that opens and
sends nothing, or sends its request head a byte at a time, is held for ever. Under
``limit_concurrency`` 280 such sockets (no token needed) made every request a plain-text
503. Here a connection must send its whole request head within ``header_timeout_s`` (from
opening, or from the first byte of a next request) and its body within ``body_timeout_s``
after the head, or it is closed; no connection count is capped by uvicorn, so idle sockets
never refuse anyone (the steps have their own gate, with JSON 503s).
"""

from __future__ import annotations

import asyncio

import h11
from uvicorn.protocols.http.h11_impl import H11Protocol

from compassnav.serve.config import LimitsConfig


class TimedH11Protocol(H11Protocol):
    """h11 with a deadline for each request's head and body (class attributes: see
    :func:`timed_protocol`)."""

    header_timeout_s: float
    body_timeout_s: float

    def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
        super().connection_made(transport)
        self._phase: object = None
        self._timer: asyncio.TimerHandle | None = None
        self._arm(h11.IDLE)

    def data_received(self, data: bytes) -> None:
        super().data_received(data)
        self._arm(self.conn.their_state)

    def on_response_complete(self) -> None:
        super().on_response_complete()  # between requests: uvicorn's keep-alive timeout
        self._disarm()

    def connection_lost(self, exc: Exception | None) -> None:
        self._disarm()
        super().connection_lost(exc)

    def _arm(self, state: object) -> None:
        """Start the deadline of the phase the client is in: its head (IDLE: h11 has no
        whole request yet) or its body (SEND_BODY); none once the request is in."""
        if state is self._phase:
            return
        self._disarm()
        if state is h11.IDLE:
            timeout = self.header_timeout_s
        elif state is h11.SEND_BODY:
            timeout = self.body_timeout_s
        else:  # DONE (the app has the request), MUST_CLOSE, ERROR...: not the client's turn
            return
        self._phase = state
        self._timer = self.loop.call_later(timeout, self._too_slow)

    def _disarm(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
        self._timer, self._phase = None, None

    def _too_slow(self) -> None:
        self._timer = None
        if not self.transport.is_closing():
            self.transport.close()


def timed_protocol(limits: LimitsConfig) -> type[TimedH11Protocol]:
    """The protocol class to hand uvicorn (``http=``) with ``limits``' read timeouts."""
    return type("TimedH11Protocol", (TimedH11Protocol,), {
        "header_timeout_s": limits.header_timeout_s, "body_timeout_s": limits.body_timeout_s})
