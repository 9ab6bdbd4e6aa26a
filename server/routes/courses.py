"""Courses for their instructors: the roster and its sign-in codes, self sign-up, the audit log."""

from __future__ import annotations

import json
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Path, Request
from pydantic import BaseModel, ConfigDict, Field

from server import roster
from server.accounts import AccountError
from server.auth import Instructor, audit, teaches
from server.deps import LabDep
from server.lab import Lab

router = APIRouter(prefix="/api", tags=["courses"])
CourseId = Annotated[str, Path(pattern=r"^[a-z0-9][a-z0-9-]{0,39}$", description="course id")]


class CourseRequest(BaseModel):
    model_config = ConfigDict(extra="forbid")

    id: str = Field(pattern=r"^[a-z0-9][a-z0-9-]{0,39}$")
    title: str = Field(default="", max_length=200)
    self_signup: bool = False


class CourseChange(BaseModel):
    model_config = ConfigDict(extra="forbid")

    self_signup: bool


def _course(lab: Lab, who: Instructor, course: str) -> dict[str, Any]:
    teaches(who, course)
    info = lab.accounts.course(course)
    if info is None:
        raise HTTPException(404, f"no course {course!r}; the instructor token makes one")
    return info


@router.post("/courses", status_code=201)
def add_course(body: CourseRequest, who: Instructor, request: Request, lab: LabDep) -> Any:
    """A course with a roster of its own (the instructor token only)."""
    if not who.admin:
        raise HTTPException(403, "only the instructor token makes courses")
    info = lab.accounts.add_course(body.id, body.title, body.self_signup)
    audit(lab, request, who, "course added", f"{body.id} self_signup={body.self_signup}")
    return info


@router.get("/courses")
def list_courses(who: Instructor, lab: LabDep) -> list[dict[str, Any]]:
    return [c for c in lab.accounts.courses() if who.may_teach(c["id"])]


@router.patch("/courses/{course}")
def change_course(
    course: CourseId, body: CourseChange, who: Instructor, request: Request, lab: LabDep
) -> dict[str, Any]:
    """Open or close self sign-up: logins off the roster may then make their own account."""
    _course(lab, who, course)
    lab.accounts.set_self_signup(course, body.self_signup)
    audit(lab, request, who, "self sign-up " + ("opened" if body.self_signup else "closed"), course)
    return lab.accounts.course(course) or {}


async def _rows(request: Request) -> tuple[list[roster.RosterRow], bool]:
    kind = request.headers.get("content-type", "").split(";")[0].strip().lower()
    data = await request.body()
    reissue = request.query_params.get("reissue", "") in ("1", "true")
    try:
        if kind == "text/csv":
            return roster.from_csv(data.decode("utf-8-sig")), reissue
        if kind == "application/json":
            body = json.loads(data)
            if not isinstance(body, dict) or not isinstance(body.get("students"), list):
                raise AccountError('roster: send {"students": [{"login", "name", ...}]}')
            return roster.from_json(body["students"]), bool(body.get("reissue", reissue))
    except (UnicodeDecodeError, ValueError) as e:
        raise HTTPException(422, f"roster: not readable ({e})") from e
    raise HTTPException(415, "send the roster as text/csv or application/json")


@router.post("/courses/{course}/roster")
async def load_roster(course: CourseId, who: Instructor, request: Request, lab: LabDep) -> Any:
    """Add or update students; each new one gets a one-time sign-in code (shown only now)."""
    _course(lab, who, course)
    try:
        rows, reissue = await _rows(request)
    except AccountError as e:
        raise HTTPException(422, str(e)) from e
    codes = lab.accounts.load_roster(course, rows, reissue)
    audit(lab, request, who, "roster loaded", f"{course}: {len(rows)} rows, {len(codes)} codes")
    return {
        "course": course,
        "rows": len(rows),
        "codes": [{**c, "link": f"/?course={course}&login={c['login']}"} for c in codes],
    }


@router.get("/courses/{course}/roster")
def get_roster(course: CourseId, who: Instructor, lab: LabDep) -> list[dict[str, Any]]:
    _course(lab, who, course)
    return lab.accounts.roster(course)


@router.post("/courses/{course}/roster/{login}/code")
def new_code(course: CourseId, login: str, who: Instructor, request: Request, lab: LabDep) -> Any:
    """A new one-time code for one student (a forgotten password); their sessions end."""
    _course(lab, who, course)
    user = lab.accounts.user(course, login)
    if user is None:
        raise HTTPException(404, f"no {login!r} on the roster of {course!r}")
    (code,) = lab.accounts.load_roster(
        course, [roster.RosterRow(login, user["name"], user["email"], user["role"])], True
    )
    lab.accounts.end_sessions(course, login)
    audit(lab, request, who, "code issued", f"{course}/{login}")
    return code


@router.delete("/courses/{course}/roster/{login}")
def remove_student(
    course: CourseId, login: str, who: Instructor, request: Request, lab: LabDep
) -> dict[str, Any]:
    _course(lab, who, course)
    if not lab.accounts.remove(course, login):
        raise HTTPException(404, f"no {login!r} on the roster of {course!r}")
    audit(lab, request, who, "removed from roster", f"{course}/{login}")
    return {"removed": login}


@router.get("/audit", tags=["instructor"])
def audit_log(who: Instructor, lab: LabDep, course: str | None = None) -> list[dict[str, Any]]:
    """Sign-ins and instructor actions, newest first: who, when (Unix time), from where."""
    if not who.admin:
        course = who.course
    return lab.accounts.audit(course)
