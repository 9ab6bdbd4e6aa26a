"""Runs: submit, list, look at, follow, cancel, download."""

from __future__ import annotations

import asyncio
import json
import time
import uuid
from collections.abc import AsyncIterator
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Path, Query, Request
from fastapi.responses import FileResponse, JSONResponse, StreamingResponse

from sedlab.results import Frames
from server.auth import Caller, Instructor, audit
from server.deps import LabDep, RoomForRuns, UploadsDep
from server.errors import field_errors_response, file_responses
from server.exports import (
    DOWNLOADS,
    MAX_PLOTTED_GRAINS,
    ExportUnavailable,
    download_path,
    frames_data,
    read_frames,
    trajectory_data,
)
from server.lab import Lab
from server.models import RunOut, RunRequest, RunStatus
from server.store import Run
from server.validation import check_request

router = APIRouter(prefix="/api", tags=["runs"])
RunId = Annotated[str, Path(pattern=r"^[0-9a-f]{32}$", description="run id")]
EVENT_POLL_SECONDS = 0.3


def run_out(run: Run) -> RunOut:
    base = f"/api/runs/{run.id}"
    return RunOut(
        **{k: getattr(run, k) for k in RunOut.model_fields if k not in ("progress", "links")},
        progress=run.progress,
        links={
            "self": base,
            "events": f"{base}/events",
            "cancel": base,
            "files": {name: f"{base}/files/{name}" for name in DOWNLOADS},
        },
    )


def owned_run(lab: Lab, who: Caller, run_id: str) -> Run:
    run = lab.store.get(run_id)
    if run is None or not who.may_see(run.owner):
        raise HTTPException(404, f"no run {run_id} of yours")
    return run


def ended_run(lab: Lab, who: Caller, run_id: str, what: str) -> Run:
    """The caller's run once it has ended: what it wrote is read only then."""
    run = owned_run(lab, who, run_id)
    if not run.status.finished:
        raise HTTPException(409, f"run {run_id} is {run.status.value}; {what} come when it ends")
    return run


@router.post("/runs", status_code=202, response_model=RunOut)
async def submit(
    body: RunRequest, who: Caller, room: RoomForRuns, lab: LabDep, uploads: UploadsDep
) -> Any:
    scene, refused = uploads.resolve(who, body.scene)
    if refused:
        return field_errors_response(refused)
    body = body.model_copy(update={"scene": scene})
    accepted, errors = await lab.checks.run(
        who.owner, lambda: check_request(body, lab.engine, lab.settings)
    )
    if accepted is None:
        return field_errors_response(errors)
    run = Run(
        id=uuid.uuid4().hex,
        owner=who.owner,
        label=body.label,
        exercise=body.exercise,
        status=RunStatus.QUEUED,
        ranks=body.ranks,
        mode=accepted.mode,
        oversubscribe=body.oversubscribe,
        wall_seconds=accepted.wall_seconds,
        scene=accepted.scene,
        created=time.time(),
        steps=accepted.plan.steps,
    )
    cap = lab.settings.per_student_cap
    if not who.instructor and not lab.store.add_if_under_cap(run, cap):
        raise HTTPException(
            429,
            f"{who.login} already has {cap} runs queued or running (the cap per student); "
            "wait for one to finish or cancel one",
        )
    if who.instructor:
        lab.store.add(run)
    lab.runner.wake()
    return JSONResponse(run_out(run).model_dump(mode="json"), status_code=202)


@router.get("/runs")
def list_runs(who: Caller, lab: LabDep) -> list[RunOut]:
    """Your runs, oldest first (your course's for its instructor, all for the token)."""
    owner, course = who.scope()
    return [run_out(r) for r in lab.store.list(owner=owner, course=course)]


@router.get("/runs/{run_id}")
def get_run(run_id: RunId, who: Caller, lab: LabDep) -> RunOut:
    return run_out(owned_run(lab, who, run_id))


@router.delete("/runs/{run_id}", status_code=202)
def cancel_run(run_id: RunId, who: Caller, request: Request, lab: LabDep) -> RunOut:
    run = owned_run(lab, who, run_id)
    if run.status.finished:
        raise HTTPException(409, f"run {run_id} has already ended ({run.status.value})")
    lab.runner.cancel(run_id, who.login)
    if run.owner != who.owner:  # an instructor stopping a student's run
        audit(lab, request, who, "run cancelled", f"{run_id} of {run.owner}")
    return run_out(owned_run(lab, who, run_id))


@router.get(
    "/runs/{run_id}/events",
    response_class=StreamingResponse,
    responses=file_responses("text/event-stream"),
)
async def run_events(run_id: RunId, who: Caller, lab: LabDep) -> StreamingResponse:
    """Server-sent events: `progress` while it changes, then one `status` when the run ends."""
    owned_run(lab, who, run_id)

    async def stream() -> AsyncIterator[str]:
        last: dict[str, Any] | None = None
        while True:
            run = await asyncio.to_thread(lab.store.get, run_id)
            if run is None:
                return
            now = {
                "status": run.status.value,
                "progress": run.progress,
                "step": run.step,
                "steps": run.steps,
                "sim_time": run.sim_time,
                "scheduler": run.scheduler,
            }
            if now != last:
                yield f"event: progress\ndata: {json.dumps(now)}\n\n"
                last = now
            if run.status.finished:
                yield f"event: status\ndata: {run_out(run).model_dump_json()}\n\n"
                return
            await asyncio.sleep(EVENT_POLL_SECONDS)

    return StreamingResponse(
        stream(),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
    )


@router.get(
    "/runs/{run_id}/files/{name:path}",
    response_class=FileResponse,
    responses=file_responses(*sorted({d.media_type for d in DOWNLOADS.values()})),
)
def download(run_id: RunId, name: str, who: Caller, lab: LabDep) -> FileResponse:
    if name not in DOWNLOADS:
        owned_run(lab, who, run_id)
        raise HTTPException(404, f"no download named {name!r}; there are: {', '.join(DOWNLOADS)}")
    ended_run(lab, who, run_id, "files")
    try:
        path = download_path(lab.runner.folder(run_id), name)
    except ExportUnavailable as e:
        raise HTTPException(404, str(e)) from e
    filename = f"{run_id[:8]}-{name.replace('/', '-')}"
    return FileResponse(path, media_type=DOWNLOADS[name].media_type, filename=filename)


def stored_frames(lab: Lab, who: Caller, run_id: str) -> Frames:
    """The frames of the caller's ended run, or 404 with why there are none."""
    ended_run(lab, who, run_id, "frames")
    try:
        return read_frames(lab.runner.folder(run_id).h5)
    except ExportUnavailable as e:
        raise HTTPException(404, str(e)) from e


@router.get("/runs/{run_id}/trajectory")
def trajectory(
    run_id: RunId,
    who: Caller,
    lab: LabDep,
    max_frames: Annotated[int, Query(ge=2, le=5000)] = 2000,
    max_grains: Annotated[int, Query(ge=1, le=500)] = MAX_PLOTTED_GRAINS,
) -> dict[str, Any]:
    """The stored frames as JSON for the page's plots, thinned to at most max_frames frames."""
    return trajectory_data(stored_frames(lab, who, run_id), max_frames, max_grains)


@router.get("/runs/{run_id}/frames")
def frames(
    run_id: RunId,
    who: Caller,
    lab: LabDep,
    max_frames: Annotated[int, Query(ge=2, le=5000)] = 400,
) -> dict[str, Any]:
    """Every grain in evenly picked frames, compact (float32 base64), for the page's 3D view."""
    return frames_data(stored_frames(lab, who, run_id), max_frames)


@router.get("/instructor/runs", tags=["instructor"])
def all_runs(who: Instructor, lab: LabDep, owner: str | None = None) -> list[RunOut]:
    """Every student's runs (of your course), or one student's (a login, or course/login)."""
    _, course = who.scope()
    if owner is not None and "/" not in owner:
        owner = f"{course or who.course}/{owner}"
    return [run_out(r) for r in lab.store.list(owner=owner, course=course)]


@router.get("/instructor/queue", tags=["instructor"])
def queue(who: Instructor, lab: LabDep) -> dict[str, Any]:
    """What the runner is doing now."""
    return {
        "cores": lab.settings.cores,
        "ranks_in_flight": lab.runner.ranks_in_flight(),
        "queued": len(lab.store.list(status=RunStatus.QUEUED)),
        "running": len(lab.store.list(status=RunStatus.RUNNING)),
    }
