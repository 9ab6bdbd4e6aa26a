"""Every download of a finished run opens with the tool it is meant for."""

from __future__ import annotations

import csv
import io
import json
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import h5py
import numpy as np
import pytest
from PIL import Image

from tests.server.conftest import Lab

SVG = "{http://www.w3.org/2000/svg}"


@pytest.fixture(scope="module")
def files(finished_run: tuple[Lab, dict, dict]) -> dict[str, bytes]:
    lab, who, run = finished_run
    out = {}
    for name, url in run["links"]["files"].items():
        r = lab.client.get(url, headers=who)
        assert r.status_code == 200, (name, r.text)
        out[name] = r.content
    return out


def h5_frames(data: bytes) -> dict[str, np.ndarray]:
    with h5py.File(io.BytesIO(data), "r") as f:
        return {k: f[k][:] for k in ("frames/time", "frames/position", "frames/velocity")}


def test_hdf5_is_the_engines_file(files: dict[str, bytes], finished_run: tuple) -> None:
    lab, _, run = finished_run
    written = (lab.app.state.lab.runner.folder(run["id"]).h5).read_bytes()
    assert files["particles.h5"] == written
    assert h5_frames(files["particles.h5"])["frames/position"].shape == (51, 1, 3)


def test_vtk_zip_holds_pvd_and_one_vtp_per_frame(files: dict[str, bytes], tmp_path: Path) -> None:
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

    zipfile.ZipFile(io.BytesIO(files["vtk.zip"])).extractall(tmp_path)
    pvd = ET.parse(tmp_path / "particles.pvd").getroot()
    entries = pvd.findall("./Collection/DataSet")
    frames = h5_frames(files["particles.h5"])
    assert len(entries) == len(frames["frames/time"]) == 51
    assert [float(e.get("timestep")) for e in entries] == list(frames["frames/time"])
    for k in (0, len(entries) - 1):
        reader = vtkXMLPolyDataReader()
        reader.SetFileName(str(tmp_path / entries[k].get("file")))
        reader.Update()
        poly = reader.GetOutput()
        assert poly.GetNumberOfPoints() == 1 and poly.GetNumberOfVerts() == 1
        points = vtk_to_numpy(poly.GetPoints().GetData())
        np.testing.assert_array_equal(points, frames["frames/position"][k])
        data = poly.GetPointData()
        velocity = vtk_to_numpy(data.GetArray("velocity"))
        np.testing.assert_array_equal(velocity, frames["frames/velocity"][k])
        assert vtk_to_numpy(data.GetArray("diameter"))[0] == 0.0005
        assert vtk_to_numpy(data.GetArray("density"))[0] == 2650
        assert vtk_to_numpy(data.GetArray("id"))[0] == 0


def test_csv_zip_is_the_engines_series(files: dict[str, bytes], finished_run: tuple) -> None:
    lab, _, run = finished_run
    csv_dir = lab.app.state.lab.runner.folder(run["id"]).csv
    z = zipfile.ZipFile(io.BytesIO(files["csv.zip"]))
    assert sorted(z.namelist()) == sorted(p.name for p in csv_dir.glob("trajectory.*.csv"))
    assert len(z.namelist()) == 51
    assert z.read("trajectory.50.csv") == (csv_dir / "trajectory.50.csv").read_bytes()


def test_timing_table_as_json_and_csv(files: dict[str, bytes]) -> None:
    timing = json.loads(files["timing.json"])
    rows = list(csv.DictReader(io.StringIO(files["timing.csv"].decode())))
    assert len(rows) == timing["ranks"] == len(timing["per_rank"])
    for row, rank in zip(rows, timing["per_rank"], strict=True):
        assert float(row["compute_seconds"]) == rank["compute_seconds"]
        assert int(row["steps"]) == timing["steps"]
        assert row["mode"] == timing["mode"]


@pytest.mark.parametrize(
    ("name", "title", "xlabel", "ylabel"),
    [
        ("trajectory", "Grain trajectory", "(m)", "(m)"),
        ("height", "Height against time", "(s)", "(m)"),
        ("speed", "Speed against time", "(s)", "(m/s)"),
    ],
)
def test_figures_have_title_labels_and_caption(
    files: dict[str, bytes], name: str, title: str, xlabel: str, ylabel: str
) -> None:
    svg = ET.fromstring(files[f"figures/{name}.svg"])
    assert svg.tag == f"{SVG}svg"
    text = files[f"figures/{name}.svg"].decode()
    # matplotlib keeps each text item's string in an SVG comment ahead of its glyphs
    for words in (title, xlabel, ylabel, "1 of 1 grain(s)", "51 frames"):
        assert words in text, words
    with Image.open(io.BytesIO(files[f"figures/{name}.png"])) as png:
        assert png.format == "PNG" and png.height > 300 and png.width > 500


def test_exports_are_made_once(finished_run: tuple, files: dict[str, bytes]) -> None:
    lab, who, run = finished_run
    exports = lab.app.state.lab.runner.folder(run["id"]).exports
    made = {p.name: p.stat().st_mtime_ns for p in exports.iterdir()}
    assert "vtk.zip" in made and "figures_speed.png" in made
    again = lab.client.get(run["links"]["files"]["vtk.zip"], headers=who)
    assert again.content == files["vtk.zip"]
    assert "attachment" in again.headers["content-disposition"]
    assert {p.name: p.stat().st_mtime_ns for p in exports.iterdir()} == made
