"""Student sessions and the engine's parameter table for the page's form."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, HTTPException, Response

from server.auth import COOKIE, INSTRUCTOR, Caller, new_session
from server.lab import Lab, get_lab
from server.models import SessionOut, SessionRequest

router = APIRouter(prefix="/api", tags=["session"])
LabDep = Annotated[Lab, Depends(get_lab)]


@router.post("/session", status_code=201)
def create_session(body: SessionRequest, response: Response, lab: LabDep) -> SessionOut:
    if body.name.lower() == INSTRUCTOR:
        raise HTTPException(422, f"the name '{body.name}' is reserved")
    token = new_session(lab, body.name)
    response.set_cookie(COOKIE, token, httponly=True, samesite="strict")
    return SessionOut(token=token, student=body.name)


@router.get("/session")
def whoami(who: Caller) -> dict[str, Any]:
    return {"name": who.name, "instructor": who.instructor}


@router.get("/schema", tags=["engine"])
def schema(lab: LabDep) -> dict[str, Any]:
    """The engine's scene parameters (`sedsim --schema`): types, units, defaults, limits."""
    return lab.engine.schema


@router.get("/limits", tags=["engine"])
def limits(lab: LabDep) -> dict[str, Any]:
    """The service's own limits on a run, on top of the engine's."""
    s = lab.settings
    return {
        "cores": s.cores,
        "max_ranks": s.max_ranks,
        "max_grains": s.max_grains,
        "max_steps": s.max_steps,
        "max_stored_values": s.max_stored_values,
        "default_wall_seconds": s.default_wall_seconds,
        "max_wall_seconds": s.max_wall_seconds,
        "per_student_cap": s.per_student_cap,
    }
