"""ParaView itself opens the exports: the .pvd series, and the CSV series via Table To Points."""

from __future__ import annotations

import io
import json
import shutil
import subprocess
import zipfile
from pathlib import Path

import pytest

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


def pvpython(tmp_path: Path, script: str, *args: str) -> dict:
    path = tmp_path / "check.py"
    path.write_text(script)
    done = subprocess.run(
        [str(XVFB), "-a", str(PVPYTHON), "--force-offscreen-rendering", str(path), *args],
        capture_output=True,
        text=True,
        timeout=120,
    )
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
