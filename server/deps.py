"""What the routes take from the lab, as FastAPI dependencies: the one place they get parts."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, HTTPException, Request

from server.lab import Lab
from server.lti import Lti
from server.releases import Releases
from server.reports import Reports
from server.storage import below_floor
from server.sweeps import SweepManager
from server.uploads import Uploads


def get_lab(request: Request) -> Lab:
    return request.app.state.lab


LabDep = Annotated[Lab, Depends(get_lab)]


def get_reports(lab: LabDep) -> Reports:
    return lab.reports


def get_releases(lab: LabDep) -> Releases:
    return lab.releases


def get_sweeps(lab: LabDep) -> SweepManager:
    return lab.sweeps


def get_uploads(lab: LabDep) -> Uploads:
    return lab.uploads


def get_lti(lab: LabDep) -> Lti:
    return lab.lti


ReportsDep = Annotated[Reports, Depends(get_reports)]
ReleasesDep = Annotated[Releases, Depends(get_releases)]
SweepsDep = Annotated[SweepManager, Depends(get_sweeps)]
UploadsDep = Annotated[Uploads, Depends(get_uploads)]
LtiDep = Annotated[Lti, Depends(get_lti)]


def room_for_runs(lab: LabDep) -> None:
    """A dependency of the routes that start runs: 507 below the free-space floor."""
    s = lab.settings
    why = below_floor([s.var_dir, s.runs_dir], s.min_free_bytes)
    if why is not None:
        raise HTTPException(507, why)


RoomForRuns = Annotated[None, Depends(room_for_runs)]
