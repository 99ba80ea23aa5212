"""The server's routes, one module per concern: :mod:`.health` (``/healthz``, ``/metrics``),
:mod:`.sessions` (create and close a session) and :mod:`.steps` (one decision). Each is a
FastAPI ``APIRouter`` reading the :class:`~compassnav.serve.state.ServerState` it is given."""

from compassnav.serve.routes.health import router as health_router
from compassnav.serve.routes.sessions import router as sessions_router
from compassnav.serve.routes.steps import router as steps_router

__all__ = ["health_router", "sessions_router", "steps_router"]
