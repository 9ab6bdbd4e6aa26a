"""The FastAPI app over the lab's parts (server/lab.py): they start and stop with it."""

from __future__ import annotations

import logging
import sys
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI
from fastapi.staticfiles import StaticFiles

from server import errors
from server.headers import SecurityHeaders
from server.lab import Lab
from server.routes import (
    courses,
    exercises,
    health,
    lti,
    reports,
    runs,
    session,
    sweeps,
    uploads,
    web,
)
from server.routes import model as model_view
from server.settings import Settings

log = logging.getLogger("sedlab")
# three.js as Debian's libjs-three installs it (scripts/setup.sh): the page's 3D view imports
# /vendor/three/three.module.js; where the folder is missing the view says so (404 here)
THREE_DIR = Path("/usr/share/javascript/three")
THREE_URL = "/vendor/three"


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings()
    lab = Lab.open(settings)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        # where the token is kept, never the token itself
        source = (
            "the SEDLAB_INSTRUCTOR_TOKEN setting"
            if settings.instructor_token
            else str((settings.var_dir / "instructor_token").resolve())
        )
        print(f"sedlab: the instructor token is in {source}", file=sys.stderr, flush=True)
        lab.start()
        try:
            yield
        finally:
            lab.close()

    app = FastAPI(
        title="sedlab",
        summary="Runs sediment-transport scenes under mpirun and hands back their files",
        lifespan=lifespan,
    )
    app.state.lab = lab
    errors.install(app)
    app.add_middleware(
        errors.BodyLimit,
        limit=settings.max_body_bytes,
        paths={
            **dict.fromkeys(reports.BIG_BODIES, settings.max_report_bytes),
            uploads.UPLOADS: settings.max_upload_bytes + 16 * 1024,  # a form's own lines
        },
    )
    app.add_middleware(SecurityHeaders, frame_ancestors=settings.frame_ancestors)
    api = errors.responses(*errors.API_ERRORS)
    for part in (session, courses, uploads, lti, runs, sweeps, exercises, model_view, reports):
        app.include_router(part.router, responses=api)
    app.include_router(health.router, responses=errors.responses(500))
    app.mount(THREE_URL, StaticFiles(directory=THREE_DIR, check_dir=False), name="three")
    app.include_router(web.router, responses=errors.responses(404, 413, 500))
    return app
