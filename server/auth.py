"""Who is asking: a session (cookie or Bearer), the instructor token, or a trusted proxy header.

A state change authenticated by something the browser sends on its own (the session cookie, the
proxy's header) must carry the X-CSRF-Token header with the value of the sedlab_csrf cookie,
which only the lab's own pages can read.
"""

from __future__ import annotations

import hashlib
import secrets
from dataclasses import replace
from typing import Annotated

from fastapi import Depends, HTTPException, Request, Response

from server.accounts import ADMIN_LOGIN, COURSE, LOGIN, Identity
from server.deps import get_lab
from server.lab import Lab

COOKIE = "sedlab_token"
CSRF_COOKIE = "sedlab_csrf"
CSRF_HEADER = "x-csrf-token"
SAFE_METHODS = ("GET", "HEAD", "OPTIONS")

__all__ = ["Identity", "Caller", "Instructor", "identity", "new_session", "end_session"]


def csrf_of(token: str) -> str:
    """The CSRF value bound to a session token (a cross-site page can read neither)."""
    return hashlib.sha256(b"sedlab-csrf\0" + token.encode()).hexdigest()[:40]


def address(request: Request) -> str:
    return request.client.host if request.client else "-"


def secure(request: Request, lab: Lab) -> bool:
    mode = lab.settings.secure_cookies
    return mode == "always" or (mode == "auto" and request.url.scheme == "https")


def set_session_cookies(response: Response, request: Request, lab: Lab, token: str) -> None:
    on_https = secure(request, lab)
    age = int(lab.settings.session_max_seconds)
    response.set_cookie(
        COOKIE, token, max_age=age, httponly=True, samesite="strict", secure=on_https, path="/"
    )
    # readable by the page's script, which sends it back as X-CSRF-Token
    response.set_cookie(
        CSRF_COOKIE, csrf_of(token), max_age=age, samesite="strict", secure=on_https, path="/"
    )


def new_session(lab: Lab, who: Identity, request: Request, response: Response) -> str:
    token = secrets.token_urlsafe(32)
    lab.accounts.add_session(token, who)
    set_session_cookies(response, request, lab, token)
    lab.accounts.record(who.owner, who.course, "sign-in", f"by {who.source}", address(request))
    return token


def end_session(lab: Lab, request: Request, response: Response) -> bool:
    token = _bearer(request) or request.cookies.get(COOKIE)
    ended = token is not None and lab.accounts.end_session(token)
    response.delete_cookie(COOKIE, path="/")
    response.delete_cookie(CSRF_COOKIE, path="/")
    return ended


def _bearer(request: Request) -> str | None:
    header = request.headers.get("authorization", "")
    scheme, _, value = header.partition(" ")
    return value.strip() if scheme.lower() == "bearer" and value.strip() else None


def _proxy_identity(request: Request, lab: Lab) -> Identity | None:
    s = lab.settings
    if not s.trusted_header or address(request) not in s.trusted_proxies:
        return None
    login = request.headers.get(s.trusted_header, "").strip()
    if not login:
        return None
    course = s.default_course
    if s.trusted_course_header:
        course = request.headers.get(s.trusted_course_header, "").strip() or course
    if not LOGIN.match(login) or login.lower() == ADMIN_LOGIN or not COURSE.match(course):
        raise HTTPException(403, f"the proxy's {s.trusted_header} names no allowed login/course")
    user = lab.accounts.user(course, login)
    if user is not None:
        return replace(lab.accounts.identity_of(user), source="proxy")
    return Identity(course, login, login, "student", "", "proxy")


def _check_csrf(request: Request, token: str | None) -> None:
    sent = request.headers.get(CSRF_HEADER, "")
    cookie = request.cookies.get(CSRF_COOKIE, "")
    expected = csrf_of(token) if token is not None else cookie
    if not (sent and cookie and secrets.compare_digest(sent, cookie)) or not (
        secrets.compare_digest(sent, expected)
    ):
        raise HTTPException(
            403,
            f"a change made with the session cookie needs the {CSRF_HEADER} header set to the "
            f"{CSRF_COOKIE} cookie's value (the lab's pages send it)",
        )


def identity(request: Request, lab: Annotated[Lab, Depends(get_lab)]) -> Identity:
    token, ambient = _bearer(request), False
    if token is None and (token := request.cookies.get(COOKIE)) is not None:
        ambient = True
    who: Identity | None
    if token is not None:
        if secrets.compare_digest(token.encode(), lab.instructor_token.encode()):
            who = Identity(
                lab.settings.default_course, ADMIN_LOGIN, "the instructor", "admin", source="token"
            )
        else:
            s = lab.settings
            who = lab.accounts.session(token, s.session_idle_seconds, s.session_max_seconds)
        if who is None:
            raise HTTPException(
                401,
                "unknown or expired session; sign in again (POST /api/session)",
                headers={"WWW-Authenticate": "Bearer"},
            )
    else:
        who = _proxy_identity(request, lab)
        ambient = who is not None
        if who is None:
            raise HTTPException(
                401,
                "who is asking? sign in with POST /api/session and send its token as a Bearer "
                f"token or in the {COOKIE} cookie",
                headers={"WWW-Authenticate": "Bearer"},
            )
    if ambient and request.method not in SAFE_METHODS:
        _check_csrf(request, token)
    request.state.identity = who
    return who


def instructor(who: Annotated[Identity, Depends(identity)]) -> Identity:
    if not who.instructor:
        raise HTTPException(403, "this needs an instructor (or the instructor token)")
    return who


def teaches(who: Identity, course: str) -> None:
    if not who.may_teach(course):
        raise HTTPException(403, f"you do not teach course {course!r}")


def audit(lab: Lab, request: Request, who: Identity, action: str, detail: str = "") -> None:
    lab.accounts.record(who.owner, who.course, action, detail, address(request))


Caller = Annotated[Identity, Depends(identity)]
Instructor = Annotated[Identity, Depends(instructor)]
