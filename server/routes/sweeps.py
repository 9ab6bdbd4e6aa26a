"""Scaling sweeps: submit a grid of runs, follow it, read its timing table, download it."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Path, Request
from fastapi.responses import FileResponse, JSONResponse

from server.auth import Caller, audit
from server.deps import LabDep, RoomForRuns, UploadsDep
from server.deps import SweepsDep as Sweeps
from server.errors import field_errors_response, file_responses
from server.sweeps import SWEEP_FILES, Sweep, SweepManager, SweepRequest

router = APIRouter(prefix="/api", tags=["sweeps"])
SweepId = Annotated[str, Path(pattern=r"^[0-9a-f]{32}$", description="sweep id")]


def sweep_out(manager: SweepManager, sweep: Sweep, with_table: bool = True) -> dict[str, Any]:
    base = f"/api/sweeps/{sweep.id}"
    done = max(0, sweep.next - (0 if sweep.done else 1))  # the one in the queue is not done
    out: dict[str, Any] = {
        "id": sweep.id,
        "owner": sweep.owner,
        "label": sweep.label,
        "status": sweep.status.value,
        "message": sweep.message,
        "created": sweep.created,
        "finished": sweep.finished,
        "cores": sweep.cores,
        "request": sweep.request,
        "runs_total": len(sweep.points),
        "runs_done": done,
        "progress": done / len(sweep.points),
        "points": [
            {
                "mode": p.mode,
                "grains": p.grains,
                "ranks": p.ranks,
                "repeat": p.repeat,
                "run": p.run_id,
            }  # fmt: skip
            for p in sweep.points
        ],
        "links": {
            "self": base,
            "cancel": base,
            "files": {name: f"{base}/files/{name}" for name in SWEEP_FILES},
        },
    }
    if with_table:
        out["table"] = manager.table(sweep).to_dict()
    return out


def owned(manager: SweepManager, who: Caller, sweep_id: str) -> Sweep:
    sweep = manager.get(sweep_id)
    if sweep is None or not who.may_see(sweep.owner):
        raise HTTPException(404, f"no sweep {sweep_id} of yours")
    return sweep


@router.post("/sweeps", status_code=202)
async def submit_sweep(
    body: SweepRequest,
    who: Caller,
    room: RoomForRuns,
    manager: Sweeps,
    lab: LabDep,
    uploads: UploadsDep,
) -> Any:
    scene, refused = uploads.resolve(who, body.scene)
    if refused:
        return field_errors_response(refused)
    body = body.model_copy(update={"scene": scene})
    sweep, errors = await lab.checks.run(who.owner, lambda: manager.submit(who.owner, body))
    if sweep is None:
        return field_errors_response(errors)
    return JSONResponse(sweep_out(manager, sweep), status_code=202)


@router.get("/sweeps")
def list_sweeps(who: Caller, manager: Sweeps) -> list[dict[str, Any]]:
    """Your sweeps, oldest first (every sweep for the instructor), without their tables."""
    owner, _ = who.scope()
    mine = [s for s in manager.list(owner) if who.may_see(s.owner)]
    return [sweep_out(manager, s, with_table=False) for s in mine]


@router.get("/sweeps/{sweep_id}")
def get_sweep(sweep_id: SweepId, who: Caller, manager: Sweeps) -> dict[str, Any]:
    """The sweep and its timing table so far (final once the status is not running)."""
    return sweep_out(manager, owned(manager, who, sweep_id))


@router.delete("/sweeps/{sweep_id}", status_code=202)
def cancel_sweep(
    sweep_id: SweepId, who: Caller, request: Request, manager: Sweeps, lab: LabDep
) -> dict[str, Any]:
    sweep = owned(manager, who, sweep_id)
    if sweep.done:
        raise HTTPException(409, f"sweep {sweep_id} has already ended ({sweep.status.value})")
    manager.cancel(sweep_id, who.login)
    if sweep.owner != who.owner:  # an instructor stopping a student's sweep
        audit(lab, request, who, "sweep cancelled", f"{sweep_id} of {sweep.owner}")
    return sweep_out(manager, sweep)


@router.get(
    "/sweeps/{sweep_id}/files/{name:path}",
    response_class=FileResponse,
    responses=file_responses(*sorted(set(SWEEP_FILES.values()))),
)
def sweep_file(sweep_id: SweepId, name: str, who: Caller, manager: Sweeps) -> FileResponse:
    sweep = owned(manager, who, sweep_id)
    if name not in SWEEP_FILES:
        raise HTTPException(404, f"no download named {name!r}; there are: {', '.join(SWEEP_FILES)}")
    try:
        path = manager.file(sweep, name)
    except ValueError as e:
        raise HTTPException(409, str(e)) from e
    filename = f"sweep-{sweep_id[:8]}-{name.replace('/', '-')}"
    return FileResponse(path, media_type=SWEEP_FILES[name], filename=filename)
