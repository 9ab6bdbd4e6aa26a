"""The 3D view of a finished run: three.js served by the service, every grain at true size in
one instanced mesh, coloured by size, the time slider, play, the camera buttons; and the words
the page says where the library is missing. One run and one signed-in page for the module."""

from __future__ import annotations

import base64
import io
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import h5py
import httpx
import numpy as np
import pytest
from matplotlib import image
from playwright.sync_api import Browser, Page, expect

from server.app import THREE_DIR
from tests.web.conftest import (
    GRAINS_3D,
    Service,
    ShownRun,
    wait_until,
)

GRAINS = GRAINS_3D
STORED = 21  # 0.1 s at output.interval 0.005 s


def picture(page: Page) -> np.ndarray:
    """The 3D view's canvas as the screen shows it: (rows, columns, RGB) in 0..255."""
    png = page.locator("#view3d canvas").screenshot()
    return (image.imread(io.BytesIO(png), format="png")[..., :3] * 255).round()


def changed(a: np.ndarray, b: np.ndarray) -> int:
    """Pixels that differ by more than a shade between two pictures."""
    return int((np.abs(a - b).max(axis=2) > 24).sum())


@pytest.fixture
def world(grains_run: ShownRun, service: Service) -> Iterator[dict[str, Any]]:
    """The run's result on show, afresh; the page's script errors fail the test."""
    grains_run.show(service)
    yield {"page": grains_run.page, "run": grains_run.run, "ctx": grains_run.context}
    assert not grains_run.problems, grains_run.problems


def test_three_is_served_from_the_service(service: Service) -> None:
    assert (THREE_DIR / "three.module.js").is_file(), "scripts/setup.sh installs libjs-three"
    r = httpx.get(f"{service.url}/vendor/three/three.module.js")
    assert r.status_code == 200
    assert "javascript" in r.headers["content-type"]
    assert "REVISION = '111'" in r.text
    assert httpx.get(f"{service.url}/vendor/three/nothing.js").status_code == 404


def test_the_frames_answer_holds_every_grain(world: dict[str, Any], service: Service) -> None:
    page = world["page"]
    data = page.request.get(f"{service.url}/api/runs/{world['run']['id']}/frames").json()
    assert data["grains"] == GRAINS and data["frames"] == STORED and len(data["time"]) == STORED
    assert data["box"] == [0.05, 0.05, 0.02] and data["flow"]["profile"] == "log"
    position = np.frombuffer(base64.b64decode(data["position"]), "<f4").reshape(STORED, GRAINS, 3)
    h5 = service.log.parent / "var" / "runs" / world["run"]["id"] / "out" / "particles.h5"
    with h5py.File(h5, "r") as f:  # the engine's file, read here without the service's reader
        np.testing.assert_allclose(position, f["frames/position"][:], rtol=1e-6, atol=1e-9)
        d = np.frombuffer(base64.b64decode(data["diameter"]), "<f4")
        np.testing.assert_allclose(d, f["particles/diameter"][:], rtol=1e-6)
    thin = page.request.get(f"{service.url}/api/runs/{world['run']['id']}/frames?max_frames=5")
    assert thin.json()["time"] == pytest.approx([0, 0.025, 0.05, 0.075, 0.1], abs=1e-9)


def test_the_grains_in_3d_over_time(
    world: dict[str, Any], shot: Callable[[Page, str], Path]
) -> None:
    page = world["page"]
    page.get_by_text("Show the grains in 3D").click()
    slider = page.get_by_label("Time in 3D")
    expect(slider).to_be_visible()
    expect(page.locator("#view3d .view3d-time")).to_have_text("t = 0 s (frame 1 of 21)")
    expect(page.locator("#view3d .view3d-caption")).to_contain_text(
        "150 grain(s) at true size in the 0.05 x 0.05 x 0.02 m box"
    )
    expect(page.locator("#view3d .view3d-caption")).to_contain_text("runs along +x")
    expect(page.locator('#view3d .view3d-key svg[aria-label="colour bar: grain diameter d (m)"]'))
    info = page.evaluate("window.sedlab.view3d().info()")
    # every grain in one draw call: box, bed, arrow (line and head) and grains
    assert info["grains"] == GRAINS and info["calls"] <= 6, info
    first = picture(page)
    assert len(np.unique(first.reshape(-1, 3), axis=0)) > 50  # not blank: shaded spheres
    page.evaluate(
        "(() => { const v = window.sedlab.view3d(); v.grains.visible = false; v.render(); })()"
    )
    bare = picture(page)
    page.evaluate(
        "(() => { const v = window.sedlab.view3d(); v.grains.visible = true; v.render(); })()"
    )
    # 150 spheres of 0.8 to 2 mm in a 50 mm box, each some ten pixels across
    assert changed(first, bare) > 3000
    shot(page, "view3d-01-start")

    slider.focus()
    page.keyboard.press("End")
    expect(page.locator("#view3d .view3d-time")).to_have_text("t = 0.1 s (frame 21 of 21)")
    last = picture(page)
    assert changed(first, last) > 500  # the grains have moved
    shot(page, "view3d-02-end")

    page.get_by_role("button", name="Turn left").click()
    turned = picture(page)
    assert changed(last, turned) > 3000
    page.locator("#view3d canvas").focus()
    page.keyboard.press("Home")
    assert changed(last, picture(page)) < 50  # back where it was

    slider.focus()
    page.keyboard.press("Home")
    page.get_by_role("button", name="Play in 3D").click()
    expect(page.get_by_role("button", name="Pause in 3D")).to_be_visible()
    wait_until(page, "window.sedlab.view3d().info().frame > 3")
    expect(page.get_by_role("button", name="Play in 3D")).to_be_visible(timeout=10_000)


def test_without_three_the_view_says_so(
    browser: Browser, service: Service, world: dict[str, Any]
) -> None:
    ctx = browser.new_context(storage_state=world["ctx"].storage_state())
    page = ctx.new_page()
    problems: list[str] = []
    page.on("pageerror", lambda e: problems.append(str(e)))
    page.route("**/vendor/three/**", lambda route: route.fulfill(status=404, body="not here"))
    ShownRun(page, world["run"], ctx, problems).show(service)
    page.get_by_text("Show the grains in 3D").click()
    status = page.locator("#view3d .view3d-status")
    expect(status).to_contain_text("needs the three.js library, which is not installed")
    expect(page.locator("#view3d canvas")).to_be_hidden()
    expect(page.locator("#plots svg.plot")).to_have_count(3)  # the rest of the result stands
    ctx.close()
    assert not problems, problems
