"""The static page in web/ at "/", when it is there; else a pointer to the API docs."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, HTTPException
from fastapi.responses import FileResponse, JSONResponse

from server.deps import LabDep

router = APIRouter(include_in_schema=False)


@router.get("/", response_model=None)
def index(lab: LabDep) -> Any:
    page = lab.settings.web_dir / "index.html"
    if page.is_file():
        return FileResponse(page)
    return JSONResponse({"name": "sedlab", "docs": "/docs", "api": "/api/schema"})


@router.get("/{path:path}")
def static(path: str, lab: LabDep) -> FileResponse:
    root = lab.settings.web_dir.resolve()
    target = (root / path).resolve()
    if path.startswith("api/") or not target.is_relative_to(root) or not target.is_file():
        raise HTTPException(404, f"nothing at /{path}")
    return FileResponse(target)
