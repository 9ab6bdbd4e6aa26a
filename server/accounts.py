"""Who may sign in, and how long: courses, rosters, sessions, LTI launch states, the audit log.

Everything secret is kept as a hash: passwords with argon2, one-time sign-in codes and session
tokens (random, 60 and 256 bits) with SHA-256. Tables live in the lab's SQLite file, made by
server/db.py.
"""

from __future__ import annotations

import hashlib
import json
import logging
import re
import secrets
import sqlite3
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

from argon2 import PasswordHasher
from argon2.exceptions import InvalidHashError, VerificationError

from server.store import connect

log = logging.getLogger("sedlab.accounts")

SCHEMA = """
DROP TABLE IF EXISTS sessions;  -- the first sessions table kept its tokens in plain text
CREATE TABLE IF NOT EXISTS courses (
    id TEXT PRIMARY KEY, title TEXT NOT NULL, self_signup INTEGER NOT NULL DEFAULT 0,
    lti_issuer TEXT, lti_context TEXT, lti_services TEXT, created REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS users (
    course TEXT NOT NULL, login TEXT NOT NULL, name TEXT NOT NULL, email TEXT NOT NULL,
    role TEXT NOT NULL, source TEXT NOT NULL, password TEXT, code TEXT, code_expires REAL,
    lti_sub TEXT, created REAL NOT NULL, PRIMARY KEY (course, login)
);
CREATE TABLE IF NOT EXISTS auth_sessions (
    token_hash TEXT PRIMARY KEY, identity TEXT NOT NULL, created REAL NOT NULL, seen REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS lti_states (
    state_hash TEXT PRIMARY KEY, nonce TEXT NOT NULL, issuer TEXT NOT NULL,
    client_id TEXT NOT NULL, created REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS audit (
    id INTEGER PRIMARY KEY AUTOINCREMENT, at REAL NOT NULL, actor TEXT NOT NULL,
    course TEXT NOT NULL, action TEXT NOT NULL, detail TEXT NOT NULL, address TEXT NOT NULL
);
CREATE INDEX IF NOT EXISTS audit_course ON audit (course, at);
"""

LOGIN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._@-]{0,63}$")
LOGIN_RULE = "1 to 64 letters, digits and . _ @ - (starting with a letter or digit)"
COURSE = re.compile(r"^[a-z0-9][a-z0-9-]{0,39}$")
COURSE_RULE = "1 to 40 lower-case letters, digits and - (starting with a letter or digit)"
ADMIN_LOGIN = "instructor"  # the instructor token's identity; never a roster login
MIN_PASSWORD, MAX_PASSWORD = 10, 256
CODE_ALPHABET = "ABCDEFGHJKLMNPQRSTUVWXYZ23456789"  # no 0/O, 1/I: read aloud or typed
STATE_SECONDS = 600  # an LTI login must come back within 10 minutes
FAILURE_WINDOW = 900.0
Role = Literal["student", "instructor", "admin"]


@dataclass(frozen=True)
class Identity:
    """One person in one course, however they signed in."""

    course: str
    login: str
    name: str
    role: Role = "student"
    email: str = ""
    source: str = "roster"  # roster, lti, proxy, token

    @property
    def owner(self) -> str:
        """The key runs, sweeps, reports and uploads are filed under."""
        return f"{self.course}/{self.login}"

    @property
    def instructor(self) -> bool:
        return self.role in ("instructor", "admin")

    @property
    def admin(self) -> bool:
        return self.role == "admin"

    def may_see(self, owner: str) -> bool:
        """A student their own; a course's instructor the course's; the lab's token everything."""
        if self.admin or owner == self.owner:
            return True
        return self.role == "instructor" and owner.startswith(self.course + "/")

    def may_teach(self, course: str) -> bool:
        return self.admin or (self.role == "instructor" and self.course == course)

    def scope(self) -> tuple[str | None, str | None]:
        """(owner, course) filters for the lists this identity may read."""
        if self.admin:
            return None, None
        if self.role == "instructor":
            return None, self.course
        return self.owner, None


class AccountError(ValueError):
    """A refusal to tell the caller as it is (a 4xx with this text)."""

    def __init__(self, message: str, status: int = 422) -> None:
        super().__init__(message)
        self.status = status


def digest(secret: str) -> str:
    return hashlib.sha256(secret.encode()).hexdigest()


def new_code() -> str:
    raw = "".join(secrets.choice(CODE_ALPHABET) for _ in range(12))
    return f"{raw[:4]}-{raw[4:8]}-{raw[8:]}"


def _code_key(code: str) -> str:
    return digest(re.sub(r"[\s-]", "", code).upper())


def check_login(login: str, field: str = "login") -> str:
    if not LOGIN.match(login) or login.lower() == ADMIN_LOGIN:
        reserved = " ('instructor' is reserved)" if login.lower() == ADMIN_LOGIN else ""
        raise AccountError(f"{field}: {login!r} is not allowed{reserved}; allowed: {LOGIN_RULE}")
    return login


def check_course(course: str, field: str = "course") -> str:
    if not COURSE.match(course):
        raise AccountError(f"{field}: {course!r} is not allowed; allowed: {COURSE_RULE}")
    return course


def check_password(password: str) -> str:
    if not MIN_PASSWORD <= len(password) <= MAX_PASSWORD:
        raise AccountError(
            f"password: {len(password)} characters; allowed {MIN_PASSWORD} to {MAX_PASSWORD}"
        )
    return password


@dataclass(frozen=True)
class RosterRow:
    login: str
    name: str
    email: str = ""
    role: Role = "student"


class Accounts:
    def __init__(
        self, path: Path, code_seconds: float, memory_kib: int = 65536, time_cost: int = 3
    ) -> None:
        self.path = path
        self.code_seconds = code_seconds
        self._hasher = PasswordHasher(time_cost=time_cost, memory_cost=memory_kib)
        self._dummy: str | None = None

    # courses
    def add_course(self, course: str, title: str, self_signup: bool = False) -> dict[str, Any]:
        check_course(course)
        with connect(self.path) as db:
            db.execute(
                "INSERT INTO courses (id, title, self_signup, created) VALUES (?, ?, ?, ?) "
                "ON CONFLICT (id) DO UPDATE SET title = excluded.title",
                (course, title or course, int(self_signup), time.time()),
            )
        return self.course(course) or {}

    def course(self, course: str) -> dict[str, Any] | None:
        with connect(self.path) as db:
            row = db.execute("SELECT * FROM courses WHERE id = ?", (course,)).fetchone()
        if row is None:
            return None
        out = dict(row)
        out["self_signup"] = bool(out["self_signup"])
        out["lti_services"] = json.loads(out["lti_services"]) if out["lti_services"] else None
        return out

    def courses(self) -> list[dict[str, Any]]:
        with connect(self.path) as db:
            ids = [r["id"] for r in db.execute("SELECT id FROM courses ORDER BY id")]
        return [c for i in ids if (c := self.course(i))]

    def set_self_signup(self, course: str, open_: bool) -> None:
        with connect(self.path) as db:
            db.execute("UPDATE courses SET self_signup = ? WHERE id = ?", (int(open_), course))

    def lti_course(self, issuer: str, context: str, title: str, services: dict[str, Any]) -> str:
        """The course an LMS context maps to (made on its first launch); its service URLs kept."""
        course = "lti-" + digest(f"{issuer}\0{context}")[:12]
        with connect(self.path) as db:
            db.execute(
                "INSERT INTO courses (id, title, lti_issuer, lti_context, lti_services, created) "
                "VALUES (?, ?, ?, ?, ?, ?) ON CONFLICT (id) DO UPDATE SET title = excluded.title, "
                "lti_services = excluded.lti_services",
                (course, title or context, issuer, context, json.dumps(services), time.time()),
            )
        return course

    # roster
    def load_roster(
        self, course: str, rows: list[RosterRow], reissue: bool = False
    ) -> list[dict[str, str]]:
        """Add or update the rows; a one-time code for each new login (or each, with reissue).
        A login whose role changes is signed out, so that no session keeps the old role."""
        now = time.time()
        codes, changed = [], []
        with connect(self.path) as db:
            db.execute("BEGIN IMMEDIATE")
            for r in rows:
                known = db.execute(
                    "SELECT role FROM users WHERE course = ? AND login = ?", (course, r.login)
                ).fetchone()
                if known is not None and known["role"] != r.role:
                    changed.append(r.login)
                if known is None:
                    db.execute(
                        "INSERT INTO users (course, login, name, email, role, source, created) "
                        "VALUES (?, ?, ?, ?, ?, 'roster', ?)",
                        (course, r.login, r.name, r.email, r.role, now),
                    )
                else:
                    db.execute(
                        "UPDATE users SET name = ?, email = ?, role = ? "
                        "WHERE course = ? AND login = ?",
                        (r.name, r.email, r.role, course, r.login),
                    )
                if known is None or reissue:
                    code = new_code()
                    db.execute(
                        "UPDATE users SET code = ?, code_expires = ? "
                        "WHERE course = ? AND login = ?",
                        (_code_key(code), now + self.code_seconds, course, r.login),
                    )
                    codes.append({"login": r.login, "name": r.name, "code": code})
            db.execute("COMMIT")
        for login in changed:
            self.end_sessions(course, login)
        return codes

    def roster(self, course: str) -> list[dict[str, Any]]:
        with connect(self.path) as db:
            rows = db.execute(
                "SELECT login, name, email, role, source, password IS NOT NULL AS signed_up, "
                "code IS NOT NULL AS code_pending FROM users WHERE course = ? ORDER BY login",
                (course,),
            ).fetchall()
        return [{**dict(r), "signed_up": bool(r["signed_up"])} for r in rows]

    def user(self, course: str, login: str) -> dict[str, Any] | None:
        with connect(self.path) as db:
            row = db.execute(
                "SELECT * FROM users WHERE course = ? AND login = ?", (course, login)
            ).fetchone()
        return dict(row) if row else None

    def remove(self, course: str, login: str) -> bool:
        with connect(self.path) as db:
            gone = db.execute(
                "DELETE FROM users WHERE course = ? AND login = ?", (course, login)
            ).rowcount
        self.end_sessions(course, login)
        return gone == 1

    def identity_of(self, user: dict[str, Any]) -> Identity:
        return Identity(
            course=user["course"],
            login=user["login"],
            name=user["name"],
            role=user["role"],
            email=user["email"],
            source=user["source"],
        )

    # signing in
    def claim(self, course: str, login: str, code: str, password: str) -> Identity | None:
        """A one-time code (once, before it expires) sets the password; None if it does not fit."""
        check_password(password)
        user = self.user(course, login)
        if (
            user is None
            or user["code"] is None
            or not secrets.compare_digest(user["code"], _code_key(code))
            or (user["code_expires"] or 0) < time.time()
        ):
            return None
        with connect(self.path) as db:
            taken = db.execute(
                "UPDATE users SET password = ?, code = NULL, code_expires = NULL "
                "WHERE course = ? AND login = ? AND code = ?",
                (self._hasher.hash(password), course, login, user["code"]),
            ).rowcount
        if taken != 1:  # another request spent the code first
            return None
        self.end_sessions(course, login)
        return self.identity_of(user)

    def verify(self, course: str, login: str, password: str) -> Identity | None:
        user = self.user(course, login)
        stored = user["password"] if user else None
        if stored is None:
            # as slow as a real check, so that the answer's time does not tell known logins
            self._dummy = self._dummy or self._hasher.hash(secrets.token_hex(16))
            stored = self._dummy
        try:
            self._hasher.verify(stored, password)
        except (VerificationError, InvalidHashError):
            return None
        if user is None or user["password"] is None:
            return None
        if self._hasher.check_needs_rehash(stored):
            with connect(self.path) as db:
                db.execute(
                    "UPDATE users SET password = ? WHERE course = ? AND login = ?",
                    (self._hasher.hash(password), course, login),
                )
        return self.identity_of(user)

    def signup(self, course: str, login: str, name: str, password: str) -> Identity:
        """Self sign-up for a login the roster lacks, while the instructor keeps it open."""
        check_password(password)
        info = self.course(course)
        if info is None or not info["self_signup"]:
            raise AccountError(
                f"course {course!r} takes no self sign-up: ask the instructor for a sign-in code",
                403,
            )
        with connect(self.path) as db:
            db.execute("BEGIN IMMEDIATE")
            if db.execute(
                "SELECT 1 FROM users WHERE course = ? AND login = ?", (course, login)
            ).fetchone():
                db.execute("ROLLBACK")
                raise AccountError(
                    f"login {login!r} is already on the roster of {course!r}: sign in with its "
                    "password or code",
                    409,
                )
            db.execute(
                "INSERT INTO users (course, login, name, email, role, source, password, created) "
                "VALUES (?, ?, ?, '', 'student', 'signup', ?, ?)",
                (course, login, name, self._hasher.hash(password), time.time()),
            )
            db.execute("COMMIT")
        return Identity(course, login, name, "student", "", "signup")

    def upsert_lti_user(self, who: Identity, sub: str) -> None:
        with connect(self.path) as db:
            db.execute(
                "INSERT INTO users (course, login, name, email, role, source, lti_sub, created) "
                "VALUES (?, ?, ?, ?, ?, 'lti', ?, ?) ON CONFLICT (course, login) DO UPDATE SET "
                "name = excluded.name, email = excluded.email, role = excluded.role, "
                "lti_sub = excluded.lti_sub",
                (who.course, who.login, who.name, who.email, who.role, sub, time.time()),
            )

    # sessions
    def add_session(self, token: str, who: Identity) -> None:
        now = time.time()
        with connect(self.path) as db:
            db.execute(
                "INSERT INTO auth_sessions (token_hash, identity, created, seen) "
                "VALUES (?, ?, ?, ?)",
                (digest(token), json.dumps(asdict(who)), now, now),
            )

    def session(self, token: str, idle: float, most: float) -> Identity | None:
        """The token's identity while the session is younger than `most` and was used within
        `idle` seconds; each use renews the idle clock. Expired sessions are deleted."""
        now = time.time()
        with connect(self.path) as db:
            row = db.execute(
                "SELECT identity, created, seen FROM auth_sessions WHERE token_hash = ?",
                (digest(token),),
            ).fetchone()
            try:
                db.execute(
                    "DELETE FROM auth_sessions WHERE created < ? OR seen < ?",
                    (now - most, now - idle),
                )
                if row is not None:
                    db.execute(
                        "UPDATE auth_sessions SET seen = ? WHERE token_hash = ?",
                        (now, digest(token)),
                    )
            except sqlite3.OperationalError as e:
                # a full or busy disk must not turn every read into an error: the clocks are
                # renewed and the old sessions swept by a later request
                log.warning("session bookkeeping not written: %s", e)
        if row is None or row["created"] < now - most or row["seen"] < now - idle:
            return None
        return Identity(**json.loads(row["identity"]))

    def end_session(self, token: str) -> bool:
        with connect(self.path) as db:
            return (
                db.execute(
                    "DELETE FROM auth_sessions WHERE token_hash = ?", (digest(token),)
                ).rowcount
                == 1
            )

    def end_sessions(self, course: str, login: str) -> None:
        with connect(self.path) as db:
            db.execute(
                "DELETE FROM auth_sessions WHERE json_extract(identity, '$.course') = ? "
                "AND json_extract(identity, '$.login') = ?",
                (course, login),
            )

    # LTI login states: each is used once, within STATE_SECONDS
    def add_state(self, state: str, nonce: str, issuer: str, client_id: str) -> None:
        with connect(self.path) as db:
            db.execute("DELETE FROM lti_states WHERE created < ?", (time.time() - STATE_SECONDS,))
            db.execute(
                "INSERT INTO lti_states VALUES (?, ?, ?, ?, ?)",
                (digest(state), nonce, issuer, client_id, time.time()),
            )

    def take_state(self, state: str) -> dict[str, Any] | None:
        with connect(self.path) as db:
            db.execute("BEGIN IMMEDIATE")
            row = db.execute(
                "SELECT * FROM lti_states WHERE state_hash = ? AND created >= ?",
                (digest(state), time.time() - STATE_SECONDS),
            ).fetchone()
            db.execute("DELETE FROM lti_states WHERE state_hash = ?", (digest(state),))
            db.execute("COMMIT")
        return dict(row) if row else None

    # audit
    def record(self, actor: str, course: str, action: str, detail: str, address: str) -> None:
        with connect(self.path) as db:
            db.execute(
                "INSERT INTO audit (at, actor, course, action, detail, address) "
                "VALUES (?, ?, ?, ?, ?, ?)",
                (time.time(), actor, course, action, detail, address),
            )

    def audit(self, course: str | None = None, limit: int = 1000) -> list[dict[str, Any]]:
        q, args = "SELECT at, actor, course, action, detail, address FROM audit", []
        if course is not None:
            q, args = q + " WHERE course = ?", [course]
        with connect(self.path) as db:
            rows = db.execute(q + " ORDER BY id DESC LIMIT ?", [*args, limit]).fetchall()
        return [dict(r) for r in rows]

    def recent_failures(self, course: str, login: str) -> int:
        with connect(self.path) as db:
            (n,) = db.execute(
                "SELECT COUNT(*) FROM audit WHERE action = 'sign-in refused' AND course = ? "
                "AND actor = ? AND at > ?",
                (course, f"{course}/{login}", time.time() - FAILURE_WINDOW),
            ).fetchone()
        return int(n)
