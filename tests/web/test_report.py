"""The report builder and the instructor's grading in a real browser against the real service.

A student makes three short runs of exercise 2 that vary the grain diameter alone, groups them
into a series on /report.html (one labelled overlay figure), writes the text for both criteria,
submits twice (both versions kept) and exports the bundle, which the grader reads. Then the
instructor grades the class on the same page, reads the scores and evidence, overrides a score
with a reason and finds the override in the gradebook CSV.
"""

from __future__ import annotations

import csv
import io
import re
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
from playwright.sync_api import APIRequestContext, Page, expect

from grading.bundle import read_zip
from grading.grade import catalog, grade_items
from tests.grading.test_handin import pdf_text
from tests.server.signin import PASSWORD
from tests.web.conftest import TEACHER_TOKEN, Service, csrf_header

EXERCISE = "single-grain-study"
DIAMETERS = [2.5e-4, 5e-4, 1e-3]  # fine, medium and coarse sand: inside the exercise's range
RUN_SECONDS = 30
# a submission, an export and a print draw the printable report (matplotlib) on the way: on a
# loaded machine the first of them in a fresh service takes several seconds
PRINT_MS = 30_000
TEXT_A = (
    "I varied the grain diameter over fine, medium and coarse sand (0.25, 0.5 and 1 mm), "
    "within the Wentworth classes of sand, and kept the density of quartz."
)
TEXT_B = (
    "As the grain diameter grows the hops get lower and shorter: the heavier grain feels "
    "relatively less drag. The density, start and flow were held fixed."
)


def instructor_token(service: Service) -> str:
    """The token the service was given (SEDLAB_INSTRUCTOR_TOKEN); its log never shows it."""
    assert TEACHER_TOKEN not in service.log.read_text()
    return TEACHER_TOKEN


def make_runs(api: APIRequestContext, service: Service, csrf: dict[str, str]) -> list[str]:
    """Three 0.05 s runs of exercise 2's scene, differing in the grain diameter only."""
    ids = []
    for d in DIAMETERS:
        made = api.post(
            f"{service.url}/api/exercises/{EXERCISE}/scene",
            data={"changes": {"particles.diameter": d}},
        )
        assert made.ok, made.text()
        scene = made.json()["scene"]
        scene.setdefault("time", {})["duration"] = 0.05
        r = api.post(
            f"{service.url}/api/runs",
            data={"scene": scene, "label": f"d = {d * 1000:g} mm"},
            headers=csrf,
        )
        assert r.status == 202, r.text()
        ids.append(r.json()["id"])
    deadline = time.monotonic() + RUN_SECONDS
    for run_id in ids:
        while (status := api.get(f"{service.url}/api/runs/{run_id}").json()["status"]) in (
            "queued",
            "running",
        ):
            assert time.monotonic() < deadline, f"run {run_id} still {status}"
            time.sleep(0.1)
        assert status == "succeeded", status
    return ids


def make_stray_run(api: APIRequestContext, service: Service, csrf: dict[str, str]) -> str:
    """A run exercise 2 keeps out: its scene changes the bed, which the exercise holds fixed."""
    made = api.post(f"{service.url}/api/exercises/{EXERCISE}/scene", data={"changes": {}})
    scene = made.json()["scene"]
    scene["bed"]["kind"] = "flat"
    scene.setdefault("time", {})["duration"] = 0.05
    r = api.post(f"{service.url}/api/runs", data={"scene": scene, "label": "flat"}, headers=csrf)
    assert r.status == 202, r.text()
    run_id = r.json()["id"]
    deadline = time.monotonic() + RUN_SECONDS
    while api.get(f"{service.url}/api/runs/{run_id}").json()["status"] in ("queued", "running"):
        assert time.monotonic() < deadline
        time.sleep(0.1)
    return run_id


def test_report_from_runs_to_gradebook(
    new_page: Callable[..., Page],
    service: Service,
    shot: Callable[[Page, str], Path],
    tmp_path: Path,
) -> None:
    # a student signs in on the report page with the keyboard
    page = new_page()
    page.goto(f"{service.url}/report.html")
    expect(page.locator("#who-line")).to_have_text(re.compile("no session yet"))
    service.student("dana")  # on the roster, and its first sign-in (the code) done
    page.get_by_label("Your login").fill("dana")
    page.get_by_label("Password").fill(PASSWORD)
    page.get_by_label("Password").press("Enter")
    expect(page.locator("#who-line")).to_have_text("Signed in as dana.")
    expect(page.locator("#runs tbody")).to_contain_text("No finished runs of this exercise yet")
    # every exercise that asks for a hand-in can be picked; exercise 1 asks for none
    options = page.locator("#exercise option")
    expect(options).to_have_count(11)
    expect(options.first).to_have_text("Exercise 2: a parameter study of one grain")
    shot(page, "report-01-signed-in")

    ids = make_runs(page.request, service, csrf_header(page))
    stray = make_stray_run(page.request, service, csrf_header(page))
    page.get_by_role("button", name="Reload my runs").click()
    # only this exercise's runs: the flat-bed run is left out and said so
    expect(page.locator("#runs tbody tr")).to_have_count(3)
    expect(page.locator("#runs tbody")).not_to_contain_text(stray[:8])
    expect(page.locator("#left-out")).to_have_text(re.compile("^1 other finished run"))
    # the page says what differs between the runs, in the exercise's words, so that a series
    # can be picked
    expect(page.locator("#runs .differs")).to_have_text(
        [f"Grain diameter = {d:g} m" for d in DIAMETERS]
    )
    expect(page.locator("#runs tbody")).not_to_contain_text("particles.")
    page.get_by_role("button", name="Add series from the ticked runs").click()
    expect(page.locator("#series-error")).to_have_text(re.compile("Tick at least two runs"))
    for d, run_id in zip(DIAMETERS, ids, strict=True):
        box = page.get_by_label(f"Pick run d = {d * 1000:g} mm ({run_id[:8]})")
        box.focus()
        box.press("Space")  # ticked from the keyboard
        expect(box).to_be_checked()
    expect(page.locator("#series-error")).to_be_empty()  # the hint goes once runs are ticked
    expect(page.locator("#ticked")).to_have_text(
        "The ticked runs differ in the grain diameter alone: a one-at-a-time series."
    )
    shot(page, "report-02-runs-ticked")
    title = page.get_by_label("Series title")
    title.fill("grain diameter")
    title.press("Enter")  # adds the series as the button does

    figure = page.locator("#series figure")
    expect(figure).to_have_count(1)
    svg = figure.locator("svg")
    expect(svg.locator("title")).to_have_text("Grain paths as the grain diameter varies")
    expect(svg.locator(".title")).to_have_text("Grain paths as the grain diameter varies")
    expect(svg.locator(".xlabel")).to_have_text("streamwise distance from the start x (m)")
    expect(svg.locator(".ylabel")).to_have_text("height of the grain's centre z (m)")
    expect(svg.locator("path")).to_have_count(3)
    expect(svg.locator(".legend")).to_have_text(["d = 0.25 mm", "d = 0.5 mm", "d = 1 mm"])
    expect(figure.locator(".warn")).to_have_count(0)  # one parameter varies: no warning
    caption = page.get_by_label("Caption of figure 1")
    expect(caption).to_be_focused()
    expect(caption).to_have_value(
        "Paths of the grain as the grain diameter varies: 0.00025 m, 0.0005 m, 0.001 m; "
        "all other parameters are held fixed."
    )
    shot(page, "report-03-series")

    # nothing is handed in without the text; the page says what is missing and goes there
    submit = page.get_by_role("button", name="Submit to the lab")
    submit.click()
    expect(page.locator("#result-error")).to_have_text(
        "Write the text for A. Choice of parameter values (step 2)."
    )
    text_a = page.get_by_label("A. Choice of parameter values")
    expect(text_a).to_be_focused()
    text_a.fill(TEXT_A)
    page.get_by_label("B. Model behaviour as one parameter varies").fill(TEXT_B)
    expect(page.locator("#text-B-count")).to_have_text(f"{len(TEXT_B.split())} words")
    page.get_by_label("Student id").fill("2001")
    # the draft checked against the rubric before it goes in; nothing is kept
    page.get_by_role("button", name="Check the draft against the rubric").click()
    expect(page.locator("#findings li").first).to_have_text(
        re.compile(r"^To do: You varied 1 of 5 parameters on their own \(Grain diameter\); not yet")
    )
    expect(page.locator("#rubric-reading li")).to_have_count(2)
    expect(page.locator("#result")).to_have_text(re.compile(r"^Checked: \d+ thing\(s\) to do"))
    shot(page, "report-04-checked")
    assert page.request.get(f"{service.url}/api/reports").json() == []
    with page.expect_download(timeout=PRINT_MS) as printed:
        page.get_by_role("button", name="Printable report (PDF)").click()
    assert printed.value.suggested_filename == f"report-{EXERCISE}.pdf"
    pdf_path = tmp_path / "report.pdf"
    printed.value.save_as(pdf_path)
    pages, text = pdf_text(pdf_path.read_bytes())
    assert pages == 2 and TEXT_B[:40] in text
    submit.click()
    expect(page.locator("#result")).to_have_text(
        re.compile("Submitted: version 1 "), timeout=PRINT_MS
    )
    expect(page.locator("#result-error")).to_be_empty()
    submit.click()
    expect(page.locator("#result")).to_have_text(
        re.compile("Submitted: version 2 "), timeout=PRINT_MS
    )
    expect(page.locator("#mine li")).to_contain_text("2 version(s)")
    expect(page.locator("#mine li")).to_contain_text("not graded yet")
    shot(page, "report-05-submitted")
    mine: list[dict[str, Any]] = page.request.get(f"{service.url}/api/reports").json()
    assert [(r["exercise"], [v["version"] for v in r["versions"]]) for r in mine] == [
        (EXERCISE, [1, 2])
    ]
    report_id = mine[0]["id"]

    # the exported zip is a bundle the grader reads, with the lab's numbers and lines in it
    with page.expect_download(timeout=PRINT_MS) as info:
        page.get_by_role("button", name="Export the bundle (zip)").click()
    assert info.value.suggested_filename == f"report-{EXERCISE}.zip"
    path = tmp_path / "bundle.zip"
    info.value.save_as(path)
    expect(page.locator("#result")).to_have_text(re.compile("Bundle exported"))
    (item,) = list(read_zip(path, "exported"))
    assert item.bundle is not None, item.error
    assert {"report.html", "report.pdf"} <= set(item.bundle.files)
    report = item.bundle.report
    assert report["student"] == {"name": "dana", "id": "2001", "login": "dana"}
    assert report["text"] == {"A": TEXT_A, "B": TEXT_B}
    (series,) = report["series"]
    assert series["varied"] == "particles.diameter" and len(series["runs"]) == 3
    assert [r["scene"]["particles"]["diameter"] for r in series["runs"]] == DIAMETERS
    (fig,) = report["figures"]
    assert fig["x"]["unit"] == fig["y"]["unit"] == "m" and "held fixed" in fig["caption"]
    assert all(len(line["x"]) == len(line["y"]) > 2 for line in fig["lines"])
    (g,) = grade_items([item], catalog())
    assert g.error is None and [c.id for c in g.criteria] == ["A", "B"]
    b_evidence = " ".join(g.criteria[1].evidence)
    assert "lacks" not in b_evidence, b_evidence  # the page's figure is titled and labelled

    # the instructor: a wrong token is said so; the right one opens the grading part
    teacher = new_page()
    teacher.goto(f"{service.url}/report.html")
    teacher.get_by_text("I am the instructor").click()
    teacher.get_by_label("Instructor token").fill("not-the-token")
    teacher.get_by_label("Instructor token").press("Enter")
    expect(teacher.locator("#who-error")).to_have_text(
        "That instructor token was not accepted; check it and try again."
    )
    teacher.get_by_label("Instructor token").fill(instructor_token(service))
    teacher.get_by_role("button", name="Sign in as the instructor").click()
    expect(teacher.locator("#who-line")).to_have_text("Signed in as the instructor.")
    expect(teacher.locator("#grades tbody")).to_contain_text("none graded yet")
    teacher.get_by_role("button", name="Grade all submitted reports").click()
    expect(teacher.locator("#grade-status")).to_have_text(
        re.compile(r"\d+ of \d+ report\(s\) graded")
    )
    row = teacher.locator("#grades tbody tr", has_text="dana")
    expect(row).to_contain_text("id 2001, v2 of 2")
    scores = {c.id: c.score for c in g.criteria}
    for cid, score in scores.items():
        expect(row).to_contain_text(f"{cid}: {score}/5")
    expect(row).to_contain_text(f"Total {sum(scores.values())}")
    details = row.locator("details")
    expect(details).to_have_count(2)
    details.nth(1).locator("summary").click()
    expect(details.nth(1).locator("li").first).to_be_visible()
    shot(teacher, "report-06-graded")

    # an override with a reason, from the keyboard; kept and shown with the grader's score
    new_b = 5 if scores["B"] != 5 else 4
    row.get_by_label("Criterion").select_option("B")
    row.get_by_label("New score (1 to 5)").fill(str(new_b))
    reason = row.get_by_label("Reason (shown to the student)")
    reason.fill("series discussed in class")
    reason.press("Enter")
    expect(teacher.locator("#grade-status")).to_have_text(
        f"Override kept: B of dana is now {new_b}."
    )
    expect(row).to_contain_text(
        f"B: {new_b}/5 (overridden; the grader gave {scores['B']}: "
        "series discussed in class (instructor))"
    )
    shot(teacher, "report-07-overridden")

    with teacher.expect_download() as book:
        teacher.get_by_role("button", name="Download the gradebook (CSV)").click()
    book_path = tmp_path / "gradebook.csv"
    book.value.save_as(book_path)
    got = teacher.request.get(
        f"{service.url}/api/reports/gradebook.csv",
        headers={"Authorization": f"Bearer {instructor_token(service)}"},
    )
    assert got.ok, got.text()
    assert got.body() == book_path.read_bytes()
    rows = {r["ID"]: r for r in csv.DictReader(io.StringIO(got.text()))}
    assert rows["2001"]["B score"] == str(new_b)
    assert rows["2001"]["Override"] == (
        f"B: {scores['B']} -> {new_b} (series discussed in class (instructor))"
    )
    # the student sees the feedback page once the instructor releases the course
    page.reload()
    expect(page.locator("#mine li")).to_contain_text("v2 graded, awaiting release")
    teacher.get_by_role("button", name="Release grades for lab").click()
    expect(teacher.locator("#release-status")).to_have_text(re.compile(r"^Released lab \("))
    page.reload()
    expect(page.locator("#mine li")).to_contain_text("feedback on v2")
    feedback = page.request.get(f"{service.url}/api/reports/{report_id}/feedback")
    assert feedback.ok and "series discussed in class" in feedback.text()


def test_a_screenshot_hand_in_from_the_page(
    new_page: Callable[..., Page],
    service: Service,
    shot: Callable[[Page, str], Path],
    tmp_path: Path,
) -> None:
    """Exercise 3 asks for a ParaView screenshot with a caption: no runs to group, a PNG of the
    student's own with the title and caption typed on the page, one answer text."""
    page = new_page()
    page.goto(f"{service.url}/report.html?exercise=paraview")
    service.student("eli")
    page.get_by_label("Your login").fill("eli")
    page.get_by_label("Password").fill(PASSWORD)
    page.get_by_label("Password").press("Enter")
    expect(page.locator("#exercise")).to_have_value("paraview")
    expect(page.locator("#asks")).to_contain_text("One screenshot (PNG)")
    expect(page.get_by_label("Your answer")).to_be_visible()
    png = tmp_path / "grains.png"
    plt.imsave(png, [[0.0, 1.0], [1.0, 0.0]])
    page.get_by_label("Figure file (PNG or SVG)").set_input_files(png)
    page.get_by_role("button", name="Add the figure").click()
    expect(page.locator("#own-error")).to_have_text(re.compile("Give the figure a title"))
    expect(page.get_by_label("Figure title")).to_be_focused()
    page.get_by_label("Figure title").fill("The grains as spheres, coloured by speed")
    page.get_by_label("Caption of the figure").fill("Colour: each grain's speed |v| in m/s.")
    page.get_by_role("button", name="Add the figure").click()
    expect(page.locator("#own-list li")).to_have_count(1)
    page.get_by_label("Your answer").fill(
        "The colour shows the speed of each grain: the grains high in the flow move fastest, "
        "the ones resting in the hollows of the bed hardly move at all."
    )
    page.get_by_role("button", name="Check the draft against the rubric").click()
    expect(page.locator("#result")).to_have_text(
        "Checked: the draft has what the exercise asks for (nothing was kept)."
    )
    expect(page.locator("#instructor-checks li").first).to_be_visible()
    shot(page, "report-08-screenshot-checked")
    page.get_by_role("button", name="Submit to the lab").click()
    expect(page.locator("#result")).to_have_text(
        re.compile("Submitted: version 1 "), timeout=PRINT_MS
    )
    (mine,) = page.request.get(f"{service.url}/api/reports").json()
    assert mine["exercise"] == "paraview"
    kept = page.request.get(f"{service.url}/api/reports/{mine['id']}/versions/1")
    (item,) = list(read_zip(kept.body(), "kept"))
    assert item.bundle is not None, item.error
    assert item.bundle.files["figures/own-1.png"] == png.read_bytes()
    assert item.bundle.report["figures"][0]["meta"] == "figures/own-1.json"
    pages, text = pdf_text(item.bundle.files["report.pdf"])
    assert pages == 2 and "Colour: each grain's speed |v| in m/s." in text


def test_a_timing_study_is_handed_in_as_its_sweep_from_the_page(
    new_page: Callable[..., Page], service: Service, tmp_path: Path
) -> None:
    """Exercise 5's hand-in is a sweep: the builder lists the student's sweeps of it, not runs."""
    page = new_page()
    page.goto(f"{service.url}/report.html?exercise=parallel-timing")
    service.student("flo")
    page.get_by_label("Your login").fill("flo")
    page.get_by_label("Password").fill(PASSWORD)
    page.get_by_label("Password").press("Enter")
    expect(page.locator("#sweeps tbody")).to_contain_text("No finished sweeps of this exercise")
    expect(page.locator("#run-step")).to_be_hidden()
    preset = page.request.get(f"{service.url}/api/exercises/parallel-timing").json()["preset"]
    body = {"scene": preset, "ranks": [1, 2], "grains": [20], "repeats": 1, "label": "tiny"}
    r = page.request.post(f"{service.url}/api/sweeps", data=body, headers=csrf_header(page))
    assert r.status == 202, r.text()
    sweep_id = r.json()["id"]
    deadline = time.monotonic() + 60
    while page.request.get(f"{service.url}/api/sweeps/{sweep_id}").json()["status"] == "running":
        assert time.monotonic() < deadline
        time.sleep(0.2)
    page.reload()
    box = page.get_by_label(f"Pick sweep tiny ({sweep_id[:8]})")
    grid = "ranks 1, 2; grains 20; 1 run(s) per point"
    expect(page.locator("#sweeps tbody")).to_contain_text(grid)
    page.get_by_role("button", name="Submit to the lab").click()
    expect(page.locator("#result-error")).to_have_text("Pick at least one sweep first (step 1).")
    box.check()
    page.get_by_label("Your answer").fill("At 20 grains two ranks are slower than one.")
    page.get_by_role("button", name="Check the draft against the rubric").click()
    # the first hand-in of a sweep draws its charts (matplotlib; kept for the next)
    expect(page.locator("#findings li").first).to_have_text(
        "To do: Sweep 'tiny' covers 2 rank count(s) and 1 grain count(s); "
        "the study needs two of each.",
        timeout=PRINT_MS,
    )
    with page.expect_download(timeout=PRINT_MS) as info:
        page.get_by_role("button", name="Export the bundle (zip)").click()
    path = tmp_path / "sweep.zip"
    info.value.save_as(path)
    (item,) = list(read_zip(path, "exported"))
    assert item.bundle is not None, item.error
    assert [s["id"] for s in item.bundle.report["sweeps"]] == [sweep_id]
    assert len(item.bundle.report["figures"]) == 3 and "report.pdf" in item.bundle.files
