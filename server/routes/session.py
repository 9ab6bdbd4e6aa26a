"""Signing in and out (roster password, one-time code, self sign-up) and the engine's table."""

from __future__ import annotations

import secrets
import time
from typing import Any

from fastapi import APIRouter, HTTPException, Request, Response

from server.accounts import AccountError, Identity, check_login
from server.auth import (
    COOKIE,
    CSRF_COOKIE,
    Caller,
    address,
    csrf_of,
    end_session,
    new_session,
    secure,
)
from server.deps import LabDep
from server.lab import Lab
from server.models import CodeClaim, SessionOut, SignIn, SignUp

router = APIRouter(prefix="/api", tags=["session"])
REFUSED = "no such sign-in: the course, login or password (or code) is wrong"


def _session_out(lab: Lab, who: Identity, token: str) -> SessionOut:
    return SessionOut(
        token=token,
        login=who.login,
        name=who.name,
        course=who.course,
        role=who.role,
        csrf=csrf_of(token),
        expires=time.time() + lab.settings.session_max_seconds,
    )


def _may_try(lab: Lab, course: str, login: str) -> None:
    """A well-formed login that has not failed too often of late."""
    try:
        check_login(login)
    except AccountError as e:
        raise HTTPException(422, str(e)) from e
    if lab.accounts.recent_failures(course, login) >= lab.settings.signin_failures:
        raise HTTPException(
            429,
            f"{lab.settings.signin_failures} failed sign-ins for {login!r} in 15 minutes; "
            "wait, or ask the instructor for a new code",
        )


def _opened(
    lab: Lab, request: Request, response: Response, body: SignIn | CodeClaim, who: Identity | None
) -> SessionOut:
    if who is None:
        lab.accounts.record(
            f"{body.course}/{body.login}", body.course, "sign-in refused", "", address(request)
        )
        raise HTTPException(401, REFUSED)
    return _session_out(lab, who, new_session(lab, who, request, response))


@router.post("/session", status_code=201)
def sign_in(body: SignIn, request: Request, response: Response, lab: LabDep) -> SessionOut:
    """Sign in with a roster login and its password (set with the one-time code first)."""
    _may_try(lab, body.course, body.login)
    who = lab.accounts.verify(body.course, body.login, body.password)
    return _opened(lab, request, response, body, who)


@router.post("/session/code", status_code=201)
def claim_code(body: CodeClaim, request: Request, response: Response, lab: LabDep) -> SessionOut:
    """The first sign-in: the instructor's one-time code, and the password to sign in with."""
    _may_try(lab, body.course, body.login)
    try:
        who = lab.accounts.claim(body.course, body.login, body.code, body.password)
    except AccountError as e:
        raise HTTPException(e.status, str(e)) from e
    return _opened(lab, request, response, body, who)


@router.post("/session/signup", status_code=201)
def sign_up(body: SignUp, request: Request, response: Response, lab: LabDep) -> SessionOut:
    """Self sign-up for a login off the roster, only while the instructor keeps it open."""
    _may_try(lab, body.course, body.login)
    try:
        who = lab.accounts.signup(body.course, body.login, body.name.strip(), body.password)
    except AccountError as e:
        raise HTTPException(e.status, str(e)) from e
    return _session_out(lab, who, new_session(lab, who, request, response))


@router.delete("/session")
def sign_out(who: Caller, request: Request, response: Response, lab: LabDep) -> dict[str, Any]:
    """End this session: its token is no longer accepted anywhere."""
    ended = end_session(lab, request, response)
    lab.accounts.record(who.owner, who.course, "sign-out", "", address(request))
    return {"signed_out": ended}


@router.get("/session")
def whoami(who: Caller, request: Request, response: Response, lab: LabDep) -> dict[str, Any]:
    if not request.cookies.get(CSRF_COOKIE) and not request.cookies.get(COOKIE):
        # a proxy-authenticated page gets its CSRF cookie here
        response.set_cookie(
            CSRF_COOKIE, secrets.token_hex(20), samesite="strict", secure=secure(request, lab)
        )
    return {
        "name": who.name,
        "login": who.login,
        "course": who.course,
        "role": who.role,
        "instructor": who.instructor,
        "source": who.source,
    }


@router.get("/courses/{course}/public", tags=["session"])
def course_public(course: str, lab: LabDep) -> dict[str, Any]:
    """What the sign-in page may show of a course: its title and whether self sign-up is open."""
    info = lab.accounts.course(course)
    if info is None:
        raise HTTPException(404, f"no course {course!r} on this lab")
    return {"id": info["id"], "title": info["title"], "self_signup": info["self_signup"]}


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
        "max_upload_bytes": s.max_upload_bytes,
    }
