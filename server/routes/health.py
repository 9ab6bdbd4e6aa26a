"""Liveness (the process answers) and readiness (it can take runs): for health checks."""

from __future__ import annotations

import asyncio

from fastapi import APIRouter
from fastapi.responses import JSONResponse

from server.deps import LabDep
from server.engine import EngineUnavailable
from server.errors import responses
from server.lab import Lab
from server.models import ReadyOut
from server.storage import below_floor, describe

router = APIRouter(prefix="/health", tags=["health"])


@router.get("/live")
def live() -> dict[str, str]:
    """The service answers (nothing else is looked at)."""
    return {"status": "live"}


def _checks(lab: Lab) -> dict[str, str]:
    s = lab.settings
    checks = {}
    try:
        lab.store.probe()
        checks["store"] = "ok"
    except Exception as e:  # whatever the store says is the answer
        checks["store"] = f"not writable: {describe(e, s.var_dir)}"
    try:
        checks["engine"] = f"ok ({lab.engine.version()})"
    except EngineUnavailable as e:
        checks["engine"] = f"does not answer: {e}"
    checks["disk"] = below_floor([s.var_dir, s.runs_dir], s.min_free_bytes) or "ok"
    return checks


@router.get("/ready", response_model=ReadyOut, responses=responses(503, model=ReadyOut))
async def ready(lab: LabDep) -> JSONResponse:
    """200 when the store takes writes, the engine answers `--version` and the disk has more
    than the free-space floor; 503 naming each check that failed."""
    checks = await asyncio.to_thread(_checks, lab)
    failed = {k: v for k, v in checks.items() if not v.startswith("ok")}
    out = ReadyOut(
        status="not ready" if failed else "ready",
        checks=checks,
        detail="; ".join(f"{k}: {v}" for k, v in failed.items()),
    )
    return JSONResponse(out.model_dump(), status_code=503 if failed else 200)
