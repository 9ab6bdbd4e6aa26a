"""ParaView itself opens the exports: the .pvd series, the CSV series via Table To Points, and
the shipped open_in_paraview.py, whose picture shows every grain at its true size."""

from __future__ import annotations

import io
import json
import shutil
import subprocess
import time
import zipfile
from pathlib import Path

import h5py
import numpy as np
import pytest
from PIL import Image
from scipy import ndimage

from tests.server.conftest import Lab

PVPYTHON = shutil.which("pvpython")
XVFB = shutil.which("xvfb-run")
pytestmark = pytest.mark.skipif(
    not (PVPYTHON and XVFB), reason="needs pvpython (Debian python3-paraview) and xvfb-run"
)

PVD_SCRIPT = """
import json, sys
from paraview.simple import PVDReader
reader = PVDReader(FileName=sys.argv[1])
times = list(reader.TimestepValues)
reader.UpdatePipeline(times[-1])
info = reader.GetDataInformation()
arrays = [reader.PointData.GetArray(i).GetName() for i in range(len(reader.PointData))]
result = {"times": times, "points": info.GetNumberOfPoints(), "arrays": arrays}
print("RESULT " + json.dumps(result))
"""

CSV_SCRIPT = """
import json, sys
from paraview.simple import CSVReader, TableToPoints
files = sys.argv[1:]
reader = CSVReader(FileName=files)
points = TableToPoints(Input=reader, XColumn="x", YColumn="y", ZColumn="z")
times = list(reader.TimestepValues)
points.UpdatePipeline(times[-1])
info = points.GetDataInformation()
bounds = info.GetBounds()
print("RESULT " + json.dumps({"times": times, "points": info.GetNumberOfPoints(), "z": bounds[4]}))
"""


def offscreen_pvpython(*args: str, timeout: float) -> subprocess.CompletedProcess:
    """pvpython with these arguments on an X server of its own (xvfb-run). ParaView connects to
    the server more than once as it starts (its OpenGL check opens a window of its own); Xvfb
    by default resets when its last client leaves, and a connection made during that reset is
    refused ("bad X server connection": 7 of 16 runs under two busy processes), so the server is
    told not to reset (0 of 20). A refused window is still tried again, a few times."""
    server = "-screen 0 1280x1024x24 -noreset"
    command = [str(XVFB), "-a", "-s", server, str(PVPYTHON), "--force-offscreen-rendering", *args]
    for attempt in range(4):
        done = subprocess.run(command, capture_output=True, text=True, timeout=timeout)
        if "CreateAWindow" not in done.stderr:
            break
        time.sleep(1 + attempt)
    return done


def pvpython(tmp_path: Path, script: str, *args: str) -> dict:
    path = tmp_path / "check.py"
    path.write_text(script)
    done = offscreen_pvpython(str(path), *args, timeout=120)
    assert done.returncode == 0, done.stderr
    line = next(x for x in done.stdout.splitlines() if x.startswith("RESULT "))
    return json.loads(line.removeprefix("RESULT "))


def fetch(finished_run: tuple[Lab, dict, dict], name: str, into: Path) -> list[str]:
    lab, who, run = finished_run
    r = lab.client.get(run["links"]["files"][name], headers=who)
    assert r.status_code == 200
    z = zipfile.ZipFile(io.BytesIO(r.content))
    z.extractall(into)
    return z.namelist()


@pytest.mark.timeout(180)
def test_paraview_opens_the_pvd_and_steps_to_the_end(finished_run, tmp_path: Path) -> None:
    fetch(finished_run, "vtk.zip", tmp_path)
    result = pvpython(tmp_path, PVD_SCRIPT, str(tmp_path / "particles.pvd"))
    assert len(result["times"]) == 51 and result["times"][-1] == pytest.approx(0.05)
    assert result["points"] == 1
    assert {"velocity", "diameter", "density", "id"} <= set(result["arrays"])


@pytest.mark.timeout(180)
def test_paraview_table_to_points_on_the_csv_series(finished_run, tmp_path: Path) -> None:
    names = fetch(finished_run, "csv.zip", tmp_path)
    ordered = sorted(names, key=lambda n: int(n.split(".")[1]))
    result = pvpython(tmp_path, CSV_SCRIPT, *(str(tmp_path / n) for n in ordered))
    assert len(result["times"]) == 51
    assert result["points"] == 1
    assert result["z"] > 0


GRAINS_SCENE = {  # exercise 4's box: 0.5 mm grains are 10 px across in a 1000 px top view
    "particles": {"count": 50, "diameter": {"distribution": "uniform", "min": 4e-4, "max": 6e-4}},
    "domain": {"size": [0.05, 0.05, 0.02]},
    "fluid": {"depth": 0.02},
    "initial": {"placement": "random", "velocity": [0.1, 0, 0]},
    "collisions": {"model": "hard-sphere"},
    "time": {"duration": 0.01},
    "output": {"interval": 0.005},
}
WIDTH = 1000


def saturated(png: Path) -> np.ndarray:
    """The pixels of the grains' colours: the bed, the water and the box outline are greys."""
    rgb = np.asarray(Image.open(png).convert("RGB"), dtype=float) / 255
    top, low = rgb.max(axis=2), rgb.min(axis=2)
    return (top - low) > 0.3 * np.maximum(top, 1e-9)


def drawn_by_hand(position: np.ndarray, diameter: np.ndarray, size: list[float]) -> np.ndarray:
    """The grains' discs seen from above on the picture's pixel grid (row 0 at the top, y max)."""
    px = size[0] / WIDTH
    rows = round(size[1] / px)
    x = (np.arange(WIDTH) + 0.5) * px
    y = size[1] - (np.arange(rows) + 0.5) * px
    disc = np.zeros((rows, WIDTH), bool)
    for (gx, gy, _), d in zip(position, diameter, strict=True):
        disc |= (x[None, :] - gx) ** 2 + (y[:, None] - gy) ** 2 <= (d / 2) ** 2
    return disc


@pytest.mark.timeout(180)
def test_the_shipped_script_shows_every_grain_at_true_size(shared_lab: Lab, tmp_path: Path) -> None:
    who = shared_lab.student("pia")
    run = shared_lab.finish(who, shared_lab.submit(who, GRAINS_SCENE)["id"])
    assert run["status"] == "succeeded", run
    names = fetch((shared_lab, who, run), "vtk.zip", tmp_path)
    assert {"open_in_paraview.py", "scene.json", "particles.pvd"} <= set(names)
    picture = tmp_path / "top.png"
    script = [str(tmp_path / "open_in_paraview.py"), str(picture), "--view", "top"]
    done = offscreen_pvpython(*script, "--time", "0", "--width", str(WIDTH), timeout=150)
    assert done.returncode == 0 and picture.is_file(), done.stderr[-2000:]
    h5 = shared_lab.client.get(run["links"]["files"]["particles.h5"], headers=who)
    (tmp_path / "p.h5").write_bytes(h5.content)
    with h5py.File(tmp_path / "p.h5") as f:
        position, diameter = f["frames/position"][0], f["particles/diameter"][:]
    expected = drawn_by_hand(position, diameter, GRAINS_SCENE["domain"]["size"])
    seen = saturated(picture)
    assert seen.shape == expected.shape
    # every grain is a blob of its own (or merged exactly where discs overlap from above)
    assert ndimage.label(seen)[1] == ndimage.label(expected)[1]
    # at true size: the covered area is the discs' area (edges antialiased: a pixel's rim)
    assert seen.sum() == pytest.approx(expected.sum(), rel=0.15)
    assert (seen & expected).sum() > 0.8 * expected.sum()
