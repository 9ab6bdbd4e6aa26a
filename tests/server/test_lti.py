"""LTI 1.3 against a platform run in the test process: a good launch, each kind of forged or
replayed launch, the roster from Names and Role Provisioning and scores back through AGS."""

from __future__ import annotations

import base64
import hashlib
import hmac
import json
import time
from collections.abc import Iterator
from typing import Any
from urllib.parse import parse_qs, urlsplit

import pytest
from fastapi.testclient import TestClient
from joserfc import jwt
from joserfc.jwk import RSAKey

from server.app import create_app
from tests.server.conftest import TEACHER, Lab, make_settings
from tests.server.lti_platform import DROP, INSTRUCTOR, Platform
from tests.server.test_releases import unread_png_draft


@pytest.fixture(scope="module")
def platform() -> Iterator[Platform]:
    p = Platform()
    yield p
    p.stop()


@pytest.fixture(scope="module")
def lti_lab(tmp_path_factory: pytest.TempPathFactory, platform: Platform) -> Iterator[Lab]:
    """One lab for the module: each test begins its own logins; none of them runs the engine."""
    var = tmp_path_factory.mktemp("lti") / "var"
    settings = make_settings(var, lti_platforms=[platform.registration()])
    with TestClient(create_app(settings)) as client:
        lab = Lab(client)
        platform.tool_jwks = client.get("/lti/jwks").json()
        yield lab


@pytest.fixture(autouse=True)
def fresh_browser(lti_lab: Lab) -> None:
    lti_lab.client.cookies.clear()


def begin(lab: Lab, platform: Platform, **params: str) -> tuple[str, str]:
    """The platform's login initiation; the lab's redirect to it with a state and a nonce."""
    query = {
        "iss": platform.issuer,
        "login_hint": "hint-77",
        "target_link_uri": "http://testserver/",
        "lti_message_hint": "msg-5",
        "client_id": platform.client_id,
        "lti_deployment_id": platform.deployment,
        **params,
    }
    r = lab.client.get("/lti/login", params=query, follow_redirects=False)
    assert r.status_code == 302, r.text
    where = urlsplit(r.headers["location"])
    assert f"{where.scheme}://{where.netloc}{where.path}" == f"{platform.url}/auth"
    q = {k: v[0] for k, v in parse_qs(where.query).items()}
    assert q["redirect_uri"] == "http://testserver/lti/launch"
    assert (q["scope"], q["response_type"], q["response_mode"], q["prompt"]) == (
        "openid",
        "id_token",
        "form_post",
        "none",
    )
    assert (q["login_hint"], q["lti_message_hint"], q["client_id"]) == (
        "hint-77",
        "msg-5",
        platform.client_id,
    )
    return q["state"], q["nonce"]


def launch(lab: Lab, state: str, id_token: str) -> Any:
    return lab.client.post(
        "/lti/launch", data={"id_token": id_token, "state": state}, follow_redirects=False
    )


def signed_in(lab: Lab, platform: Platform, **claims: Any) -> dict[str, str]:
    state, nonce = begin(lab, platform)
    r = launch(lab, state, platform.id_token(nonce, **claims))
    assert r.status_code == 303 and r.headers["location"] == "/", r.text
    token = lab.client.cookies["sedlab_token"]
    lab.client.cookies.clear()
    return {"Authorization": f"Bearer {token}"}


def test_good_launch(lti_lab: Lab, platform: Platform) -> None:
    state, nonce = begin(lti_lab, platform)
    r = launch(lti_lab, state, platform.id_token(nonce))
    assert r.status_code == 303 and r.headers["location"] == "/"
    me = lti_lab.client.get("/api/session").json()
    assert me["name"] == "Ada Lovelace" and me["login"] == "s-1001" and me["role"] == "student"
    assert me["source"] == "lti" and me["course"].startswith("lti-")
    course = lti_lab.client.get(f"/api/courses/{me['course']}/public").json()
    assert course["title"] == "Sediment 101"
    teacher = signed_in(lti_lab, platform, sub="t-9", roles=[INSTRUCTOR], name="Prof. Noether")
    roster = lti_lab.client.get(f"/api/courses/{me['course']}/roster", headers=teacher)
    assert roster.status_code == 200
    assert {r["login"]: r["source"] for r in roster.json()} == {"s-1001": "lti", "t-9": "lti"}
    audit = lti_lab.client.get("/api/audit", headers=teacher).json()
    assert [(a["actor"], a["action"]) for a in audit[:2]] == [
        (f"{me['course']}/t-9", "sign-in"),
        (f"{me['course']}/s-1001", "sign-in"),
    ]
    assert all(a["address"] == "testclient" and a["at"] > 0 for a in audit)


def b64(data: bytes) -> str:
    return base64.urlsafe_b64encode(data).rstrip(b"=").decode()


def forged(platform: Platform, nonce: str, how: str) -> str:
    now = int(time.time())
    if how == "signed by another key":
        other = RSAKey.generate_key(2048, parameters={"kid": platform.key.kid})
        return platform.id_token(nonce, key=other)
    if how == "alg none":
        good = platform.id_token(nonce).split(".")
        return "eyJhbGciOiJub25lIiwidHlwIjoiSldUIn0." + good[1] + "."
    if how == "HS256 keyed with the public key":  # made by hand: joserfc refuses to
        head = b64(json.dumps({"alg": "HS256", "kid": platform.key.kid}).encode())
        body = platform.id_token(nonce).split(".")[1]
        secret = platform.key.as_pem(private=False)
        sig = hmac.new(secret, f"{head}.{body}".encode(), hashlib.sha256).digest()
        return f"{head}.{body}.{b64(sig)}"
    if how == "payload changed after signing":
        head, body, sig = platform.id_token(nonce).split(".")
        other = platform.id_token(nonce, sub="t-9", roles=[INSTRUCTOR]).split(".")[1]
        assert other != body
        return ".".join([head, other, sig])
    changes: dict[str, Any] = {
        "another issuer": {"iss": "https://evil.example"},
        "another audience": {"aud": "someone-else"},
        "several audiences, azp not ours": {"aud": [platform.client_id, "x"], "azp": "x"},
        "expired": {"exp": now - 600, "iat": now - 900},
        "issued in the future": {"iat": now + 600, "exp": now + 900},
        "no nonce": {"nonce": DROP},
        "the nonce of another login": {"nonce": "n" * 43},
        "unknown deployment": {"lti_deployment_id": "deployment-666"},
        "another message type": {"lti_message_type": "LtiDeepLinkingRequest"},
        "LTI 1.1 version": {"lti_version": "1.1"},
        "no course context": {"lti_context": DROP},
        "no subject": {"sub": DROP},
    }[how]
    if "nonce" in changes or "sub" in changes:  # claims the platform's helper always sets
        claims = platform.claims(nonce)
        for k, v in changes.items():
            claims.pop(k)
            if v is not DROP:
                claims[k] = v
        return jwt.encode({"alg": "RS256", "kid": platform.key.kid}, claims, platform.key)
    return platform.id_token(nonce, **changes)


FORGERIES = [
    "signed by another key",
    "alg none",
    "HS256 keyed with the public key",
    "payload changed after signing",
    "another issuer",
    "another audience",
    "several audiences, azp not ours",
    "expired",
    "issued in the future",
    "no nonce",
    "the nonce of another login",
    "unknown deployment",
    "another message type",
    "LTI 1.1 version",
    "no course context",
    "no subject",
]


@pytest.mark.parametrize("how", FORGERIES)
def test_forged_launch_is_refused(lti_lab: Lab, platform: Platform, how: str) -> None:
    state, nonce = begin(lti_lab, platform)
    r = launch(lti_lab, state, forged(platform, nonce, how))
    assert r.status_code == 401 and r.json()["detail"].startswith("LTI launch refused"), r.text
    assert "sedlab_token" not in r.cookies
    assert lti_lab.client.get("/api/session").status_code == 401
    refused = lti_lab.client.get("/api/audit", headers=TEACHER).json()
    assert refused[0]["action"] == "lti launch refused"


def test_replayed_launch_is_refused(lti_lab: Lab, platform: Platform) -> None:
    state, nonce = begin(lti_lab, platform)
    token = platform.id_token(nonce)
    assert launch(lti_lab, state, token).status_code == 303
    lti_lab.client.cookies.clear()
    # the same state and token again, with the state cookie put back: the state is spent
    lti_lab.client.cookies.set("sedlab_lti_state", state, path="/lti/")
    again = launch(lti_lab, state, token)
    assert again.status_code == 401 and "used already" in again.json()["detail"]
    # a fresh login does not make the old token good: its nonce is not the new login's
    fresh, _ = begin(lti_lab, platform)
    r = launch(lti_lab, fresh, token)
    assert r.status_code == 401 and "nonce" in r.json()["detail"]


def test_launch_needs_the_browser_that_began_the_login(lti_lab: Lab, platform: Platform) -> None:
    state, nonce = begin(lti_lab, platform)
    lti_lab.client.cookies.clear()  # another browser: it has no state cookie
    r = launch(lti_lab, state, platform.id_token(nonce))
    assert r.status_code == 401 and "state does not match" in r.json()["detail"]
    other, _ = begin(lti_lab, platform)  # this browser's state, the first login's token
    r = launch(lti_lab, state, platform.id_token(nonce))
    assert r.status_code == 401


def test_login_from_an_unknown_platform(lti_lab: Lab, platform: Platform) -> None:
    for params in [{"iss": "https://evil.example"}, {"lti_deployment_id": "d-x"}]:
        query = {"iss": platform.issuer, "login_hint": "h", **params}
        r = lti_lab.client.get("/lti/login", params=query, follow_redirects=False)
        assert r.status_code == 400 and "refused" in r.json()["detail"]


def test_roster_from_names_and_roles(lti_lab: Lab, platform: Platform) -> None:
    teacher = signed_in(lti_lab, platform, sub="t-9", roles=[INSTRUCTOR])
    course = lti_lab.client.get("/api/session", headers=teacher).json()["course"]
    r = lti_lab.client.post(f"/api/courses/{course}/roster/sync", headers=teacher)
    assert r.status_code == 200 and r.json()["members"] == 3, r.text  # the inactive one left out
    roster = {u["login"]: u for u in lti_lab.client.get(
        f"/api/courses/{course}/roster", headers=teacher).json()}  # fmt: skip
    assert roster["s-1002"]["name"] == "Alan Turing" and roster["t-9"]["role"] == "instructor"
    assert roster["s-1001"]["email"] == "ada@uni.example" and "s-1003" not in roster
    assert {u["source"] for u in roster.values()} == {"lti"}
    assert not any(u["code_pending"] or u["signed_up"] for u in roster.values())
    student = signed_in(lti_lab, platform)
    assert (
        lti_lab.client.post(f"/api/courses/{course}/roster/sync", headers=student).status_code
        == 403
    )


def test_scores_to_the_gradebook(lti_lab: Lab, platform: Platform) -> None:
    """Only released scores are posted: nothing before the release, never a held report."""
    student = signed_in(lti_lab, platform)
    held = signed_in(lti_lab, platform, sub="s-1002", name="Alan Turing")
    draft = {
        "student": {"id": "1001"},
        "exercise": "single-grain-study",
        "text": {"A": "I varied the diameter.", "B": "It hopped lower."},
        "series": [],
        "figures": [],
    }
    r = lti_lab.client.post("/api/reports", json=draft, headers=student)
    assert r.status_code == 201, r.text
    r = lti_lab.client.post("/api/reports", json=unread_png_draft(), headers=held)
    assert r.status_code == 201, r.text
    teacher = signed_in(lti_lab, platform, sub="t-9", roles=[INSTRUCTOR])
    course = lti_lab.client.get("/api/session", headers=teacher).json()["course"]
    graded = lti_lab.client.post("/api/reports/grade", json={}, headers=teacher).json()
    g, waits = sorted(graded["grades"], key=lambda g: g["student"]["login"])
    assert g["student"]["login"] == "s-1001" and g["criteria"]
    assert waits["student"]["login"] == "s-1002" and waits["total"] is None
    platform.lineitems.clear(), platform.scores.clear()
    r = lti_lab.client.post(f"/api/courses/{course}/scores", headers=teacher)
    assert r.json() == {"scores_posted": 0, "students": 0} and not platform.scores  # unreleased
    released = lti_lab.client.post(f"/api/courses/{course}/release", headers=teacher)
    assert released.status_code == 201 and (
        released.json()["released"],
        released.json()["held"],
    ) == (1, 1)
    r = lti_lab.client.post(f"/api/courses/{course}/scores", headers=teacher)
    assert r.status_code == 200, r.text
    n = len(g["criteria"]) + 1
    assert r.json() == {"scores_posted": n, "students": 1}
    items = {i["resourceId"]: i for i in platform.lineitems}
    assert set(items) == {f"single-grain-study:{c['id']}" for c in g["criteria"]} | {
        "single-grain-study:total"
    }
    total = platform.scores[items["single-grain-study:total"]["id"]][0]
    assert total["userId"] == "s-1001" and total["scoreGiven"] == g["total"]
    assert total["scoreMaximum"] == 5 * len(g["criteria"])
    assert total["gradingProgress"] == "FullyGraded" and total["activityProgress"] == "Completed"
    for c in g["criteria"]:
        (s,) = platform.scores[items[f"single-grain-study:{c['id']}"]["id"]]
        assert (s["scoreGiven"], s["scoreMaximum"]) == (c["score"], 5)
    assert all(s["userId"] != "s-1002" for posted in platform.scores.values() for s in posted)
    # a second release adds scores to the same line items, makes none new
    lti_lab.client.post(f"/api/courses/{course}/scores", headers=teacher)
    assert len(platform.lineitems) == n and not platform.refused
    audit = [a["action"] for a in lti_lab.client.get("/api/audit", headers=teacher).json()]
    assert "grades released to LMS" in audit and "graded" in audit
