"""One chat-completions POST with a deadline and a size limit, retried with a capped
backoff inside a per-step time budget (the distillation teacher's and the ``openai``
policy's transport alike).

Why each bound: httpx's ``timeout`` limits each socket read, so a reply that trickles in
a byte at a time never times out; a backoff that doubles without a cap turns
``--retries 20`` into days per step; a 50 MB reply is neither a chat completion nor
something to keep in a cache. Every way a step can fail to get a reply ends in
:class:`NoReply` (transient: distillation's ``--resume`` retries the unit, the policy
counts an invalid answer) or :class:`EndpointRefused` (the endpoint refuses: retrying
cannot help).
"""

from __future__ import annotations

import email.utils
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

MAX_BACKOFF_S = 30.0
"""Longest wait between two attempts, whatever the doubling or a server's Retry-After."""
MAX_RESPONSE_BYTES = 1 << 20
"""Largest reply body accepted (a 2,024-token chat completion is ~10 KB)."""
DEFAULT_STEP_BUDGET_S = 900.0
"""Total time one decision step may spend on requests, retries and waits (at least one
request's timeout): past it the step gives up and its unit is recorded as failed."""
ERROR_TEXT_CHARS = 300


class EndpointRefused(RuntimeError):
    """The endpoint refused the request for a reason retrying cannot fix (4xx other than 429)."""


class NoReply(RuntimeError):
    """No usable reply within the retries and the step's time budget (transient)."""


class _Retry(Exception):
    """One attempt failed in a retryable way; ``counter`` names what to count."""

    def __init__(self, counter: str, why: str, retry_after: float | None = None) -> None:
        super().__init__(why)
        self.counter, self.retry_after = counter, retry_after


@dataclass
class EndpointCounters:
    """What the requests of a run met (kept in the run's manifest or results)."""

    requests: int = 0
    cache_hits: int = 0
    timeouts: int = 0  # read timeouts and total deadlines passed
    http_errors: int = 0
    retries: int = 0
    bad_bodies: int = 0  # HTTP 200 whose body is not a chat completion (retried, never cached)
    too_large: int = 0  # replies over MAX_RESPONSE_BYTES (retried, never cached)
    malformed: int = 0  # answers that are not one valid <answer>k</answer> (re-asked)
    gave_up: int = 0


def retry_after_s(value: str | None) -> float | None:
    """A ``Retry-After`` header (seconds or an HTTP date) in seconds, or None."""
    if not value:
        return None
    try:
        return max(0.0, float(value))
    except ValueError:
        pass
    try:
        when = email.utils.parsedate_to_datetime(value)
    except (TypeError, ValueError):
        return None
    return max(0.0, when.timestamp() - time.time())


class Transport:
    """POSTs a chat-completions body; returns the assistant text or raises."""

    def __init__(self, client: Any, endpoint: str, timeout_s: float, retries: int, backoff_s: float,
                 counters: EndpointCounters, sleep: Callable[[float], None] = time.sleep,
                 max_bytes: int = MAX_RESPONSE_BYTES) -> None:
        import httpx  # noqa: PLC0415

        self._httpx, self._client, self.endpoint = httpx, client, endpoint
        self.timeout_s, self.retries, self.backoff_s = timeout_s, retries, backoff_s
        self.counters, self._sleep, self.max_bytes = counters, sleep, max_bytes

    def _once(self, body: dict[str, Any]) -> str:
        """One attempt, bounded by the total deadline and the size limit."""
        httpx = self._httpx
        deadline = time.monotonic() + self.timeout_s
        self.counters.requests += 1
        try:
            with self._client.stream("POST", self.endpoint, json=body) as resp:
                status = resp.status_code
                if status == 429 or status >= 500:
                    raise _Retry("http_errors", f"HTTP {status}", retry_after_s(resp.headers.get("retry-after")))
                declared = resp.headers.get("content-length", "")
                if declared.isdigit() and int(declared) > self.max_bytes:
                    raise _Retry("too_large", f"reply of {declared} bytes exceeds {self.max_bytes}")
                chunks, size = [], 0
                for chunk in resp.iter_bytes():
                    size += len(chunk)
                    if size > self.max_bytes:
                        raise _Retry("too_large", f"reply exceeds {self.max_bytes} bytes")
                    if time.monotonic() > deadline:
                        raise _Retry("timeouts", f"reply not complete within the {self.timeout_s:g} s deadline")
                    chunks.append(chunk)
        except httpx.TimeoutException:
            raise _Retry("timeouts", f"no reply within {self.timeout_s:g} s") from None
        except httpx.TransportError as exc:
            raise _Retry("http_errors", f"{type(exc).__name__}: {exc}") from None
        raw = b"".join(chunks)
        if status >= 400:
            raise EndpointRefused(f"endpoint answered HTTP {status}: {raw[:ERROR_TEXT_CHARS].decode(errors='replace')}")
        try:
            return str(json.loads(raw)["choices"][0]["message"]["content"] or "")
        except (ValueError, KeyError, IndexError, TypeError):
            raise _Retry("bad_bodies", "HTTP 200 whose body is not a chat completion") from None

    def post(self, body: dict[str, Any], step_deadline: float) -> str:
        """The reply text; :class:`NoReply` once the retries or the step's time
        budget (``step_deadline``, a ``time.monotonic()`` value) run out."""
        delay, wait, why = self.backoff_s, 0.0, "the step time budget was spent before the request"
        for attempt in range(self.retries + 1):
            if attempt or time.monotonic() >= step_deadline:
                wait = min(wait, MAX_BACKOFF_S)
                if time.monotonic() + wait >= step_deadline:
                    why += " (step time budget spent)" if attempt else ""
                    break
                self.counters.retries += 1
                self._sleep(wait)
            try:
                return self._once(body)
            except _Retry as exc:
                setattr(self.counters, exc.counter, getattr(self.counters, exc.counter) + 1)
                why = str(exc)
                if exc.retry_after is None:
                    wait, delay = delay, min(delay * 2, MAX_BACKOFF_S)
                else:  # the server said when: that long, up to the cap
                    wait = exc.retry_after
        self.counters.gave_up += 1
        raise NoReply(f"endpoint {self.endpoint} gave no usable reply: {why}")
