"""Profile tables a student uploads and their scenes name (`fluid.table: "name.csv"`)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Path, Request
from fastapi.responses import FileResponse

from server.auth import Caller
from server.deps import UploadsDep
from server.errors import file_responses, responses
from server.uploads import NAME, NAME_RULE, UploadRefused, Uploads

router = APIRouter(prefix="/api", tags=["uploads"])
UPLOADS = "/api/uploads"  # its body gets settings.max_upload_bytes
Name = Annotated[str, Path(max_length=64, pattern=NAME.pattern, description=NAME_RULE)]


UPLOAD_BODY = {
    "parameters": [
        {
            "name": "name",
            "in": "query",
            "required": False,
            "schema": {"type": "string", "pattern": NAME.pattern},
            "description": "the file's name when the body is the table itself",
        }
    ],
    "requestBody": {
        "required": True,
        "content": {
            "text/csv": {"schema": {"type": "string"}},
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "properties": {"file": {"type": "string", "format": "binary"}},
                    "required": ["file"],
                }
            },
        },
    },
}


@router.post("/uploads", status_code=201, responses=responses(415), openapi_extra=UPLOAD_BODY)
async def upload(request: Request, who: Caller, uploads: UploadsDep) -> dict[str, Any]:
    """A u(z) table as CSV: a multipart field 'file', or the body itself with ?name=."""
    kind = request.headers.get("content-type", "").split(";")[0].strip().lower()
    name = request.query_params.get("name", "")
    if kind.startswith("multipart/"):
        form = await request.form()
        part = form.get("file")
        if part is None or isinstance(part, str):
            raise HTTPException(422, "file: send the table in a form field named 'file'")
        name = name or (part.filename or "")
        data = await part.read()
    elif kind in ("text/csv", "text/plain", "application/octet-stream"):
        data = await request.body()
    else:
        raise HTTPException(415, "send the table as multipart/form-data or text/csv")
    try:
        return uploads.save(who, name, data)
    except UploadRefused as e:
        raise HTTPException(422, str(e)) from e


@router.get("/uploads")
def list_uploads(who: Caller, uploads: UploadsDep) -> list[dict[str, Any]]:
    """Your uploads (only yours: the instructor's own area is its own too)."""
    return uploads.list(who)


def _mine(uploads: Uploads, who: Caller, name: str) -> Any:
    try:
        path = uploads.path(who, name)
    except UploadRefused as e:
        raise HTTPException(422, str(e)) from e
    if path is None:
        raise HTTPException(404, f"no upload {name!r} of yours")
    return path


@router.get("/uploads/{name}", response_class=FileResponse, responses=file_responses("text/csv"))
def get_upload(name: Name, who: Caller, uploads: UploadsDep) -> FileResponse:
    return FileResponse(_mine(uploads, who, name), media_type="text/csv", filename=name)


@router.delete("/uploads/{name}")
def delete_upload(name: Name, who: Caller, uploads: UploadsDep) -> dict[str, Any]:
    uploads.delete(who, _mine(uploads, who, name).name)
    return {"deleted": name}
