"""``GET /healthz`` (no auth: a load balancer's probe) and ``GET /metrics`` (Prometheus)."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import Response

from compassnav.serve.metrics import CONTENT_TYPE
from compassnav.serve.state import State

router = APIRouter()


@router.get("/healthz")
async def healthz(state: State):
    cfg = state.cfg
    return {"status": "ok", "policy": cfg.policy, "stop": cfg.stop, "sessions": len(state.store),
            "steps_in_flight": state.gate.busy}


@router.get("/metrics")
async def prometheus(state: State):
    metrics = state.metrics
    metrics.sessions.set(len(state.store))
    metrics.steps_in_flight.set(state.gate.busy)
    return Response(metrics.render(), media_type=CONTENT_TYPE)
