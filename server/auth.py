"""Who is asking: a student's session token, the instructor token, or a trusted proxy header."""

from __future__ import annotations

import secrets
from dataclasses import dataclass
from typing import Annotated

from fastapi import Depends, HTTPException, Request

from server.lab import Lab, get_lab

COOKIE = "sedlab_token"
INSTRUCTOR = "instructor"


@dataclass(frozen=True)
class Identity:
    name: str
    instructor: bool = False

    def may_see(self, owner: str) -> bool:
        return self.instructor or owner == self.name


def new_session(lab: Lab, student: str) -> str:
    token = secrets.token_urlsafe(32)
    lab.store.add_session(token, student)
    return token


def _token(request: Request) -> str | None:
    header = request.headers.get("authorization", "")
    scheme, _, value = header.partition(" ")
    if scheme.lower() == "bearer" and value.strip():
        return value.strip()
    return request.cookies.get(COOKIE)


def identity(request: Request, lab: Annotated[Lab, Depends(get_lab)]) -> Identity:
    token = _token(request)
    if token is not None:
        if secrets.compare_digest(token.encode(), lab.instructor_token.encode()):
            return Identity(INSTRUCTOR, instructor=True)
        student = lab.store.session_student(token)
        if student is not None:
            return Identity(student)
        raise HTTPException(401, "unknown or expired token; get a new one from POST /api/session")
    trusted = lab.settings.trusted_header
    if trusted and (name := request.headers.get(trusted, "").strip()):
        return Identity(name)
    raise HTTPException(
        401,
        "who is asking? send the token from POST /api/session as a Bearer token "
        f"or in the {COOKIE} cookie",
        headers={"WWW-Authenticate": "Bearer"},
    )


def instructor(who: Annotated[Identity, Depends(identity)]) -> Identity:
    if not who.instructor:
        raise HTTPException(403, "this needs the instructor token")
    return who


Caller = Annotated[Identity, Depends(identity)]
Instructor = Annotated[Identity, Depends(instructor)]
