"""What the report builder offers for one exercise, and a bundle's sweeps filled in by the lab.

A run or sweep belongs to an exercise when its scene is the exercise's preset with only the open
fields changed (sedlab.exercises.strays): runs of other exercises, a sweep's own runs and runs
made by hand are left out. A timing study's evidence is its sweeps; every other hand-in's is its
runs.
"""

from __future__ import annotations

from typing import Any

from grading.bundle import Bundle
from grading.handin import handins, texts
from grading.printable import html_page, pdf
from sedlab.exercises import Catalog, get_key, is_timing_study, strays
from server.models import RunStatus, SweepStatus
from server.store import Store
from server.sweeps import Sweep, SweepManager

SWEEP_FIGURES = ("speedup", "efficiency", "time")  # what a timing study's hand-in shows
SWEEP_TABLES = ("table.csv", "weak.csv", "fits.csv")


class HandInRefused(Exception):
    """A sweep the bundle names cannot go into it; the text says why."""


def evidence(
    cat: Catalog,
    ex: dict[str, Any],
    preset: dict[str, Any],
    owner: str,
    store: Store,
    sweeps: SweepManager,
) -> dict[str, Any]:
    """The exercise's hand-in: its texts, its open fields, and the caller's runs or sweeps.

    `preset` is the exercise's preset as the engine resolves it, since a run keeps its scene
    resolved; a sweep keeps the scene it was asked for, the preset as the exercise gives it."""
    fields = [
        {"key": f["key"], "label": f["label"], "unit": f.get("unit", "")}
        for f in ex.get("fields", [])
        if not f["key"].startswith("sweep.")
    ]
    done = [r for r in store.list(owner=owner) if r.status is RunStatus.SUCCEEDED]
    timing = is_timing_study(ex)
    runs = [] if timing else [r for r in done if not strays(ex, r.scene, preset)]
    mine = [s for s in sweeps.list(owner) if s.status is SweepStatus.SUCCEEDED] if timing else []
    kept = [s for s in mine if not strays(ex, s.request.get("scene", {}))]
    return {
        "exercise": {
            "id": ex["id"],
            "title": ex["title"],
            "hand_in": ex.get("hand_in", []),
            "timing_study": timing,
        },
        "handins": handins(cat),
        "texts": texts(ex),
        "fields": fields,
        "runs": [
            {
                "id": r.id,
                "label": r.label,
                "created": r.created,
                "values": {f["key"]: get_key(r.scene, f["key"]) for f in fields},
            }
            for r in runs
        ],
        "sweeps": [_sweep_entry(s) for s in kept],
        "left_out": {"runs": len(done) - len(runs), "sweeps": len(mine) - len(kept)},
    }


def _sweep_entry(s: Sweep) -> dict[str, Any]:
    grid = {k: s.request.get(k) for k in ("ranks", "grains", "modes", "repeats", "box")}
    return {"id": s.id, "label": s.label, "created": s.created, "grid": grid}


def fill_sweeps(
    report: dict[str, Any], files: dict[str, bytes], owner: str, sweeps: SweepManager
) -> list[str]:
    """Put each named sweep of the caller's into the bundle: its grid, scene, tables and charts
    (as SVG figures the grader reads, each with the PNG beside it for the PDF)."""
    warnings: list[str] = []
    entries = report.get("sweeps")
    if not isinstance(entries, list):
        return warnings
    figures = report.setdefault("figures", [])
    seen: set[str] = set()
    for entry in entries:
        if not isinstance(entry, dict) or not isinstance(entry.get("id"), str):
            continue
        if entry["id"] in seen:
            raise HandInRefused(f"sweep {entry['id']} is listed twice")
        seen.add(entry["id"])
        sweep = sweeps.get(entry["id"])
        if sweep is None or sweep.owner != owner:
            warnings.append(f"sweep {entry['id']} is not one of your sweeps in the lab")
            continue
        if sweep.status is not SweepStatus.SUCCEEDED:
            raise HandInRefused(f"sweep {sweep.id} has not succeeded ({sweep.status.value})")
        try:
            _put_sweep(entry, sweep, sweeps, files, figures)
        except ValueError as e:  # a sweep without timed points draws no chart
            raise HandInRefused(f"sweep {sweep.id}: {e}") from e
    return warnings


def _put_sweep(
    entry: dict[str, Any],
    sweep: Sweep,
    sweeps: SweepManager,
    files: dict[str, bytes],
    figures: list[Any],
) -> None:
    folder = f"sweeps/{sweep.id[:8]}"
    entry.update(_sweep_entry(sweep))
    entry["scene"] = sweep.request.get("scene", {})
    entry["table"] = f"{folder}/table.csv"
    for name in SWEEP_TABLES:
        files[f"{folder}/{name}"] = sweeps.file(sweep, name).read_bytes()
    for name in SWEEP_FIGURES:
        for fmt in ("svg", "png"):
            path = sweeps.file(sweep, f"figures/{name}.{fmt}")
            files[f"figures/sweep-{sweep.id[:8]}-{name}.{fmt}"] = path.read_bytes()
        fig_id = f"sweep-{sweep.id[:8]}-{name}"
        figures[:] = [f for f in figures if not (isinstance(f, dict) and f.get("id") == fig_id)]
        figures.append(
            {
                "id": fig_id,
                "kind": "svg",
                "file": f"figures/sweep-{sweep.id[:8]}-{name}.svg",
                "caption": f"The {name} chart of sweep {sweep.label or sweep.id[:8]}: "
                f"{', '.join(map(str, entry['grid']['ranks']))} ranks at "
                f"{', '.join(map(str, entry['grid']['grains']))} grains, the scene held fixed.",
            }
        )


def printables(bundle: Bundle, ex: dict[str, Any] | None) -> None:
    """Put the printable report beside the bundle's own files: report.html and report.pdf."""
    bundle.files["report.html"] = html_page(bundle, ex).encode()
    bundle.files["report.pdf"] = pdf(bundle, ex)
