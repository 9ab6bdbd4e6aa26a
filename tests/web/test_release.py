"""Review before release on the instructor's page, in a real browser against the real service.

Two students of one course hand in (through the API: no engine run is needed); one report has a
PNG figure the grader cannot read, so its B waits for a human look. The course's instructor
signs in on /report.html, sees the held report in the review queue and what a release sends,
releases the course, accepts the held report's scores after a look and releases again; the
student sees "awaiting release" until then, and the Canvas file holds only released scores.
"""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Callable, Iterator
from pathlib import Path

import httpx
import pytest
from playwright.sync_api import Page, expect

from grading.grade import catalog
from grading.gradebook import load_comments
from tests.grading.test_server import bank_texts
from tests.server.signin import PASSWORD, first_sign_in
from tests.server.test_releases import draft, unread_png_draft
from tests.web.conftest import TEACHER_TOKEN, Service

COURSE = "release-web"
ITEM = catalog().get("single-grain-study")["title"]


@pytest.fixture(scope="module")
def own_service(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Service]:
    """A service of its own: the instructor token's grading view lists every course's reports,
    so the graded ones here would show in the other page tests' class view."""
    svc = Service(tmp_path_factory.mktemp("release-web") / "var")
    yield svc
    svc.stop()


def sign_in_on_report_page(page: Page, service: Service, login: str) -> None:
    page.goto(f"{service.url}/report.html")
    page.get_by_label("Course", exact=True).fill(COURSE)
    page.get_by_label("Your login").fill(login)
    page.get_by_label("Password").fill(PASSWORD)
    page.get_by_label("Password").press("Enter")


def test_review_and_release_from_the_page(
    new_page: Callable[..., Page], own_service: Service, shot: Callable[[Page, str], Path]
) -> None:
    service = own_service
    with httpx.Client(base_url=service.url, timeout=60) as api:  # a loaded machine is slow
        first_sign_in(api, TEACHER_TOKEN, "prof", COURSE, "instructor")
        for login, body in [("ann", draft()), ("bob", unread_png_draft())]:
            token = first_sign_in(api, TEACHER_TOKEN, login, COURSE)["token"]
            r = api.post("/api/reports", json=body, headers={"Authorization": f"Bearer {token}"})
            assert r.status_code == 201, r.text

    student = new_page()
    sign_in_on_report_page(student, service, "ann")
    expect(student.locator("#who-line")).to_have_text("Signed in as ann.")
    expect(student.locator("#mine li")).to_contain_text("not graded yet")

    teacher = new_page()
    sign_in_on_report_page(teacher, service, "prof")
    expect(teacher.locator("#who-line")).to_have_text("Signed in as the instructor.")
    teacher.get_by_role("button", name="Grade all submitted reports").click()
    expect(teacher.locator("#grade-status")).to_have_text("2 of 2 report(s) graded.")
    teacher.get_by_role("button", name="Check the class for shared work").click()
    expect(teacher.locator("#release-status")).to_have_text(
        "2 report(s) checked: no shared work found.",
        timeout=60_000,  # the class check, loaded
    )
    queue = teacher.locator("#queue tbody tr")
    expect(queue).to_have_count(1)
    expect(queue).to_contain_text("bob")
    expect(queue).to_contain_text("B needs a human look")
    counts = teacher.locator("#release-counts")
    expect(counts).to_have_text("1 report(s) will go out, 1 stay held. Nothing released yet.")
    release = teacher.get_by_role("button", name=f"Release grades for {COURSE}")
    expect(release).to_be_enabled()
    ann_row = teacher.locator("#grades tbody tr", has_text=re.compile(r"^ann"))
    expect(ann_row).to_contain_text("graded, not released yet")
    bob_row = teacher.locator("#grades tbody tr", has_text=re.compile(r"^bob"))
    expect(bob_row).to_contain_text("Total held")
    shot(teacher, "release-01-queue")

    # graded but not released: the student waits
    student.reload()
    expect(student.locator("#mine li")).to_contain_text("v1 graded, awaiting release")
    expect(student.locator("#mine a", has_text="feedback")).to_have_count(0)

    release.click()
    expect(teacher.locator("#release-status")).to_have_text(
        f"Released {COURSE} (release 1): 1 report(s) went out, 1 stay held."
    )
    expect(counts).to_have_text(
        re.compile(r"^0 report\(s\) will go out, 1 stay held, 1 already released\. Last release: ")
    )
    expect(release).to_be_disabled()
    expect(ann_row).to_contain_text(re.compile("released .* by prof"))
    student.reload()
    expect(student.locator("#mine a", has_text="feedback on v1")).to_have_count(1)

    # the held report: decided after a look, unreleased until the next release
    held = queue.first
    comment = held.get_by_label("Comment (kept in the audit log")
    picks = held.locator("datalist option").evaluate_all("os => os.map(o => o.value)")
    bank = load_comments()
    assert picks and all(p.split(": ", 1)[1] in bank_texts(bank) for p in picks), picks
    comment.fill(picks[0] + " The PNG's axes are labelled.")  # picked from the bank, then edited
    held.get_by_role("button", name="Accept the grader's scores").click()
    expect(teacher.locator("#release-status")).to_have_text(
        re.compile(
            r"^bob: unreleased: decided after the release of .*; release again to send it\.$"
        )
    )
    expect(queue).to_have_text("No report is held.")
    expect(bob_row).to_contain_text("Looked at by the instructor: Figure 'p1'")
    expect(bob_row).to_contain_text("the grader gave 1: the grader's score accepted on review")
    expect(counts).to_have_text(re.compile(r"^1 report\(s\) will go out, 0 stay held, 1 already"))
    shot(teacher, "release-02-decided")
    release.click()
    expect(teacher.locator("#release-status")).to_have_text(
        f"Released {COURSE} (release 2): 2 report(s) went out, 0 stay held."
    )
    with teacher.expect_download() as got:
        teacher.get_by_role("button", name="Canvas gradebook (CSV)").click()
    rows = {
        r["SIS Login ID"]: r
        for r in csv.DictReader(io.StringIO(Path(got.value.path()).read_text(encoding="utf-8")))
    }
    assert rows["ann"][ITEM] != "" and rows["bob"][ITEM] != ""
    shot(teacher, "release-03-released")
