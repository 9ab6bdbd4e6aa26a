"""The FastAPI app: its parts start with the app and the runner stops with it."""

from __future__ import annotations

import logging
import sys
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI

from server import errors
from server.lab import Lab
from server.routes import exercises, reports, runs, session, sweeps, web
from server.settings import Settings

log = logging.getLogger("sedlab")


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or Settings()
    lab = Lab.open(settings)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        source = "SEDLAB_INSTRUCTOR_TOKEN" if settings.instructor_token else "var/instructor_token"
        print(
            f"sedlab: instructor token {lab.instructor_token} (from {source})",
            file=sys.stderr,
            flush=True,
        )
        lab.runner.start()
        try:
            yield
        finally:
            lab.runner.shutdown()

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
        paths=dict.fromkeys(reports.BIG_BODIES, settings.max_report_bytes),
    )
    app.include_router(session.router)
    app.include_router(runs.router)
    app.include_router(sweeps.router)
    app.include_router(exercises.router)
    app.include_router(reports.router)
    app.include_router(web.router)
    return app
