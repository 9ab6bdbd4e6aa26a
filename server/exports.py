"""Downloads made from a run's files: VTK and CSV series, the timing table, figures.

Each is made once, on first request, into the run's exports/ folder and served from there.
"""

from __future__ import annotations

import base64
import csv
import io
import json
import os
import tempfile
import threading
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from sedlab import results
from sedlab.results import Frames
from server.rundir import RunDir

PARAVIEW_SCRIPT = Path(__file__).resolve().parents[1] / "sedlab" / "paraview_open.py"
CSV_COLUMNS = ["x", "y", "z", "vx", "vy", "vz", "id", "diameter"]
MAX_PLOTTED_GRAINS = 50


class ExportUnavailable(Exception):
    """The run has nothing this download could be made from; the text says why."""


def read_frames(h5: Path) -> Frames:
    """The run's frames (sedlab/results.py reads the file), or why there are none."""
    try:
        return results.read_frames(h5)
    except results.ResultsError as e:
        raise ExportUnavailable(str(e)) from e


def frame_table(frames: Frames, k: int) -> np.ndarray:
    """Frame k as rows of CSV_COLUMNS."""
    return np.column_stack([frames.position[k], frames.velocity[k], frames.ids, frames.diameter])


TRAJECTORY_VALUES = 20_000  # frames x grains one trajectory answer holds at most


FRAMES_VALUES = 500_000  # frames x grains one compact frames answer holds at most


def pick_frames(stored: int, budget: int) -> np.ndarray:
    """At most `budget` (at least 2) of `stored` frames, evenly spread, first and last among."""
    budget = max(2, budget)
    return np.unique(np.linspace(0, stored - 1, min(stored, budget)).round().astype(int))


def float32_text(values: np.ndarray) -> str:
    """An array as little-endian float32 bytes in base64: a tenth of the size of JSON numbers."""
    return base64.b64encode(np.ascontiguousarray(values, dtype="<f4").tobytes()).decode("ascii")


def frames_data(frames: Frames, max_frames: int) -> dict[str, Any]:
    """Every grain's position in evenly picked frames, for the page's 3D view, with the box, the
    bed and the flow of the resolved scene. `position` is float32 base64 shaped (time, grains, 3);
    `diameter` and `density` are float32 base64 too."""
    n = len(frames.ids)
    stored = len(frames.time)
    picks = pick_frames(stored, min(max_frames, FRAMES_VALUES // max(n, 1)))
    scene = frames.scene
    fluid = scene.get("fluid", {})
    return {
        "frames": stored,
        "grains": n,
        "time": frames.time[picks].tolist() if stored else [],
        "position": float32_text(frames.position[picks] if stored else np.zeros((0, n, 3))),
        "diameter": float32_text(frames.diameter),
        "density": float32_text(frames.density),
        "box": scene.get("domain", {}).get("size"),
        "bed": scene.get("bed", {}).get("kind"),
        "flow": {k: fluid.get(k) for k in ("profile", "velocity", "shear_velocity", "depth")},
    }


def trajectory_data(frames: Frames, max_frames: int, max_grains: int) -> dict[str, Any]:
    """Times, positions and velocities for plotting: the first grains, frames evenly picked.

    The first and the last frame are always among those picked; `frames` and `grains` count
    what the run stored, `time` and the arrays hold what was picked.
    """
    shown = min(len(frames.ids), max_grains)
    stored = len(frames.time)
    picks = pick_frames(stored, min(max_frames, TRAJECTORY_VALUES // max(shown, 1)))
    return {
        "frames": stored,
        "grains": len(frames.ids),
        "ids": frames.ids[:shown].tolist(),
        "diameter": frames.diameter[:shown].tolist(),
        "density": frames.density[:shown].tolist(),
        "time": frames.time[picks].tolist(),
        "position": frames.position[picks, :shown].tolist(),
        "velocity": frames.velocity[picks, :shown].tolist(),
    }


def write_vtk_zip(folder: RunDir, dest: Path) -> None:
    """particles.pvd and one frames/particles_K.vtp per frame, the frame's time on each entry;
    scene.json and open_in_paraview.py, which opens them with the lesson's pipeline."""
    from vtkmodules.util.numpy_support import numpy_to_vtk
    from vtkmodules.vtkCommonCore import vtkPoints
    from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
    from vtkmodules.vtkIOXML import vtkXMLPolyDataWriter

    frames = read_frames(folder.h5)
    n = len(frames.ids)
    verts = vtkCellArray()
    for i in range(n):
        verts.InsertNextCell(1)
        verts.InsertCellPoint(i)
    entries = []
    with tempfile.TemporaryDirectory(dir=dest.parent) as tmp, _zip(dest) as zf:
        for k, t in enumerate(frames.time):
            poly = vtkPolyData()
            points = vtkPoints()
            points.SetData(numpy_to_vtk(np.ascontiguousarray(frames.position[k]), deep=True))
            poly.SetPoints(points)
            poly.SetVerts(verts)
            for name, values in [
                ("velocity", frames.velocity[k]),
                ("diameter", frames.diameter),
                ("density", frames.density),
                ("id", frames.ids),
            ]:
                array = numpy_to_vtk(np.ascontiguousarray(values), deep=True)
                array.SetName(name)
                poly.GetPointData().AddArray(array)
            poly.GetPointData().SetActiveVectors("velocity")
            poly.GetPointData().SetActiveScalars("diameter")
            name = f"frames/particles_{k:06d}.vtp"
            path = Path(tmp) / f"{k}.vtp"
            writer = vtkXMLPolyDataWriter()
            writer.SetFileName(str(path))
            writer.SetInputData(poly)
            if writer.Write() != 1:
                raise ExportUnavailable(f"VTK could not write frame {k}")
            zf.write(path, name)
            path.unlink()
            entries.append(
                f'    <DataSet timestep="{float(t)!r}" part="0" file={quoteattr(name)}/>'
            )
        pvd = "\n".join(
            [
                '<?xml version="1.0"?>',
                '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
                "  <Collection>",
                *entries,
                "  </Collection>",
                "</VTKFile>",
                "",
            ]
        )
        zf.writestr("particles.pvd", pvd)
        zf.writestr("scene.json", json.dumps(frames.scene, indent=2))
        zf.write(PARAVIEW_SCRIPT, "open_in_paraview.py")


def write_csv_zip(folder: RunDir, dest: Path) -> None:
    """The engine's csv/trajectory.K.csv series; made from particles.h5 when the run wrote none."""
    engine_files = sorted(folder.csv.glob("trajectory.*.csv")) if folder.csv.is_dir() else []
    with _zip(dest) as zf:
        if engine_files:
            for path in engine_files:
                zf.write(path, path.name)
            return
        frames = read_frames(folder.h5)
        for k in range(len(frames.time)):
            buf = io.StringIO()
            np.savetxt(buf, frame_table(frames, k), delimiter=",", fmt="%.17g")
            zf.writestr(f"trajectory.{k}.csv", ",".join(CSV_COLUMNS) + "\n" + buf.getvalue())


def timing_rows(timing: dict[str, Any]) -> tuple[list[str], list[dict[str, Any]]]:
    """One row per rank, the run's totals repeated on each: a tidy table."""
    run_keys = [k for k, v in timing.items() if isinstance(v, str | int | float | bool)]
    ranks = timing.get("per_rank") or [{}]
    rank_keys = list(dict.fromkeys(k for r in ranks for k in r))
    return run_keys + [k for k in rank_keys if k not in run_keys], [
        {**{k: timing[k] for k in run_keys}, **r} for r in ranks
    ]


def write_timing_csv(folder: RunDir, dest: Path) -> None:
    try:
        timing = json.loads(folder.timing.read_text())
    except (OSError, ValueError) as e:
        raise ExportUnavailable("this run wrote no timing.json") from e
    columns, rows = timing_rows(timing)
    with open(dest, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)


FIGURES: dict[str, tuple[str, str, str]] = {
    # name: (title, x label, y label)
    "trajectory": ("Grain trajectory", "streamwise distance x (m)", "height above the bed z (m)"),
    "height": ("Height against time", "time t (s)", "height above the bed z (m)"),
    "speed": ("Speed against time", "time t (s)", "speed |v| (m/s)"),
}


def figure_writer(name: str, fmt: str) -> Callable[[RunDir, Path], None]:
    def write(folder: RunDir, dest: Path) -> None:
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib.figure import Figure

        frames = read_frames(folder.h5)
        title, xlabel, ylabel = FIGURES[name]
        fig = Figure(figsize=(7, 4.5))
        ax = fig.add_subplot()
        shown = min(len(frames.ids), MAX_PLOTTED_GRAINS)
        for i in range(shown):
            pos, vel = frames.position[:, i], frames.velocity[:, i]
            x, y = {
                "trajectory": (pos[:, 0], pos[:, 2]),
                "height": (frames.time, pos[:, 2]),
                "speed": (frames.time, np.linalg.norm(vel, axis=1)),
            }[name]
            ax.plot(x, y, lw=1, label=f"grain {frames.ids[i]}" if shown <= 5 else None)
        ax.set_title(title)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        if 1 < shown <= 5:
            ax.legend()
        fig.text(
            0.5, 0.01, caption(frames, shown), ha="center", va="bottom", fontsize=7.5, wrap=True
        )
        fig.subplots_adjust(bottom=0.2)
        fig.savefig(dest, format=fmt, dpi=120)

    return write


def caption(frames: Frames, shown: int) -> str:
    t = frames.scene.get("time", {})
    span = f"t = 0 to {frames.time[-1]:g} s" if len(frames.time) else "no frames"
    return (
        f"{shown} of {len(frames.ids)} grain(s), d = {_spread(frames.diameter)} m, "
        f"rho_s = {_spread(frames.density)} kg/m^3; {t.get('integrator', '?')} integrator, "
        f"dt = {t.get('dt', '?')} s; {len(frames.time)} frames, {span}."
    )


def _spread(values: np.ndarray) -> str:
    lo, hi = float(values.min()), float(values.max())
    return f"{lo:g}" if lo == hi else f"{lo:g} to {hi:g}"


def _copy_of(path_of: Callable[[RunDir], Path], what: str) -> Callable[[RunDir], Path]:
    def source(folder: RunDir) -> Path:
        path = path_of(folder)
        if not path.is_file():
            raise ExportUnavailable(f"this run wrote no {what}")
        return path

    return source


@dataclass(frozen=True)
class Download:
    media_type: str
    source: Callable[[RunDir], Path] | None = None  # a file the engine wrote, served as it is
    build: Callable[[RunDir, Path], None] | None = None  # else made into exports/ once


DOWNLOADS: dict[str, Download] = {
    "particles.h5": Download("application/x-hdf5", source=_copy_of(lambda f: f.h5, "particles.h5")),
    "timing.json": Download("application/json", source=_copy_of(lambda f: f.timing, "timing.json")),
    "timing.csv": Download("text/csv", build=write_timing_csv),
    "vtk.zip": Download("application/zip", build=write_vtk_zip),
    "csv.zip": Download("application/zip", build=write_csv_zip),
    **{
        f"figures/{name}.{fmt}": Download(media, build=figure_writer(name, fmt))
        for name in FIGURES
        for fmt, media in [("svg", "image/svg+xml"), ("png", "image/png")]
    },
}

_locks: dict[Path, threading.Lock] = {}
_locks_guard = threading.Lock()


def download_path(folder: RunDir, name: str) -> Path:
    """The file for a download name from DOWNLOADS, made first if it is not made yet."""
    item = DOWNLOADS[name]
    if item.source is not None:
        return item.source(folder)
    assert item.build is not None
    dest = folder.exports / name.replace("/", "_")
    with _locks_guard:
        lock = _locks.setdefault(dest, threading.Lock())
    with lock:
        if not dest.exists():
            dest.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=dest.parent, prefix=".part-")
            os.close(fd)
            try:
                item.build(folder, Path(tmp))
                os.replace(tmp, dest)
            finally:
                Path(tmp).unlink(missing_ok=True)
    return dest


class _zip(zipfile.ZipFile):
    def __init__(self, dest: Path) -> None:
        super().__init__(dest, "w", compression=zipfile.ZIP_DEFLATED)
