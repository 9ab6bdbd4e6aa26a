"""axe-core (the pinned axe-playwright-python ships axe.min.js) checks each state of the pages:
signed out, an exercise open, a finished run with its plots and the 3D view, the report
builder and the instructor's grading. A violation of impact serious or critical fails."""

from __future__ import annotations

from collections.abc import Callable
from importlib.resources import files
from typing import Any

from playwright.sync_api import Page, expect

from tests.web.conftest import TEACHER_TOKEN, Service, ShownRun

AXE = (files("axe_playwright_python") / "axe.min.js").read_text(encoding="utf-8")
FAILS = {"serious", "critical"}


def violations(page: Page) -> list[dict[str, Any]]:
    """axe's serious and critical violations on the page as it is now."""
    if not page.evaluate("typeof window.axe === 'object'"):
        page.evaluate(AXE)  # evaluated by the browser's debugger: the pages' CSP allows it
    found = page.evaluate("axe.run(document, {resultTypes: ['violations']})")["violations"]
    for v in found:
        if v["impact"] not in FAILS:  # in the test's output, for the next person to fix
            print(f"axe, {v['impact']}: {v['id']} at {[n['target'] for n in v['nodes'][:3]]}")
    return [v for v in found if v["impact"] in FAILS]


def words(found: list[dict[str, Any]]) -> str:
    return "\n".join(
        f"{v['id']} ({v['impact']}): {v['help']} at {[n['target'] for n in v['nodes'][:5]]}"
        for v in found
    )


def check(page: Page, state: str) -> None:
    found = violations(page)
    assert not found, f"{state}:\n{words(found)}"


def test_no_serious_violation_in_any_state(
    new_page: Callable[..., Page], service: Service, grains_run: ShownRun
) -> None:
    out = new_page()
    out.goto(service.url)
    expect(out.get_by_role("heading", name="Sign in")).to_be_visible()
    check(out, "signed out")
    # the check can fail: a button with no name is a critical violation
    out.evaluate("document.body.append(document.createElement('button'))")
    assert "button-name" in {v["id"] for v in violations(out)}

    page = grains_run.page
    for exercise, title in [
        ("single-grain-study", "Exercise 2: a parameter study of one grain"),
        ("parallel-timing", "Exercise 5: the parallel code and its timing study"),
    ]:
        page.goto(f"{service.url}/#{exercise}")
        page.reload()
        expect(page.get_by_role("heading", name=title)).to_be_visible()
        check(page, f"signed in, {exercise} open")

    grains_run.show(service)
    page.get_by_text("Show the grains in 3D").click()
    expect(page.get_by_label("Time in 3D")).to_be_visible()
    expect(page.locator("#plots svg.plot")).to_have_count(3)
    check(page, "a finished run with its plots and the 3D view")

    page.goto(f"{service.url}/report.html?exercise={grains_run.run['exercise']}")
    expect(page.locator("#who-line")).to_have_text("Signed in as vera.")
    check(page, "the report builder")

    teacher = new_page()
    teacher.goto(f"{service.url}/report.html")
    teacher.get_by_text("I am the instructor").click()
    teacher.get_by_label("Instructor token").fill(TEACHER_TOKEN)
    teacher.get_by_role("button", name="Sign in as the instructor").click()
    expect(teacher.locator("#who-line")).to_have_text("Signed in as the instructor.")
    check(teacher, "the instructor's grading")
    assert not grains_run.problems, grains_run.problems
