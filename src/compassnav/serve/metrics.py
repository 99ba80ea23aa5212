"""The server's Prometheus metrics (``GET /metrics``), one registry per app.

Requests and their latency by route and status, the model calls' latency (policy and
Stop Agent separately, so a slow endpoint shows apart from the server's own work), errors
by code and the open sessions. Names follow Prometheus' conventions (``_total``,
``_seconds``).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager

from prometheus_client import (
    CollectorRegistry,
    Counter,
    Gauge,
    Histogram,
    disable_created_metrics,
    generate_latest,
)
from prometheus_client.exposition import CONTENT_TYPE_LATEST

LATENCY_BUCKETS_S = (0.005, 0.01, 0.025, 0.05, 0.075, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 60.0)
"""Histogram buckets: the server's own work is tens of milliseconds, a VLM call seconds."""

CONTENT_TYPE = CONTENT_TYPE_LATEST

disable_created_metrics()  # the *_created series double the exposition and no dashboard reads them


class ServerMetrics:
    def __init__(self) -> None:
        self.registry = CollectorRegistry()
        r = self.registry
        self.requests = Counter("compassnav_requests_total", "HTTP requests", ["route", "status"], registry=r)
        self.latency = Histogram("compassnav_request_latency_seconds", "HTTP request latency", ["route"],
                                 buckets=LATENCY_BUCKETS_S, registry=r)
        self.model_latency = Histogram("compassnav_model_latency_seconds", "policy / Stop Agent call latency",
                                       ["agent"], buckets=LATENCY_BUCKETS_S, registry=r)
        self.errors = Counter("compassnav_errors_total", "error responses by code", ["code"], registry=r)
        self.sessions = Gauge("compassnav_sessions_open", "open navigation sessions", registry=r)
        self.steps_in_flight = Gauge("compassnav_steps_in_flight", "steps being computed", registry=r)

    @contextmanager
    def model_call(self, agent: str) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.model_latency.labels(agent).observe(time.perf_counter() - t0)

    def render(self) -> bytes:
        return generate_latest(self.registry)
