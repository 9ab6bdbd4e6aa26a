"""Scaling sweeps: a grid of rank counts x grain counts (x modes) x repeats, one run per point.

A sweep puts its runs into the normal queue one at a time, so that its points never time each
other; the table (sedlab.scaling) is made from the runs' timing.json as they finish. Each sweep is
a row of the lab's SQLite file (server/db.py), so a restarted service carries on with the points
left; its final table and downloads are files under var/sweeps/<id>/.
"""

from __future__ import annotations

import copy
import json
import logging
import math
import os
import sqlite3
import tempfile
import threading
import time
import uuid
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, field_validator

from sedlab import machine_load
from sedlab.figures import FIGURES, FORMATS, write_figure
from sedlab.scaling import TIMED_FIELDS, Sample, Table, build_table
from server.engine import Engine
from server.models import FieldError, Ranks, RunRequest, RunStatus, SweepStatus, WallSeconds
from server.runner import Runner
from server.settings import Settings
from server.store import Run, Store
from server.validation import check_request

log = logging.getLogger("sedlab.sweeps")
# per-rank values of timing.json the machine model reads, besides compute_seconds
MODEL_COUNTS = TIMED_FIELDS[1:]
MAX_RUNS = 240  # points x repeats of one sweep

SCHEMA = """
CREATE TABLE IF NOT EXISTS sweeps (
    id TEXT PRIMARY KEY,
    owner TEXT NOT NULL,
    label TEXT NOT NULL,
    created REAL NOT NULL,
    cores INTEGER NOT NULL,
    request TEXT NOT NULL,
    scenes TEXT NOT NULL,
    points TEXT NOT NULL,
    wall_seconds REAL NOT NULL,
    steps TEXT NOT NULL,
    status TEXT NOT NULL,
    finished REAL,
    message TEXT NOT NULL,
    next INTEGER NOT NULL,
    failures INTEGER NOT NULL
);
CREATE INDEX IF NOT EXISTS sweeps_owner ON sweeps (owner, created);
"""

# name: (media type, what it is made from)
SWEEP_FILES: dict[str, str] = {
    "table.json": "application/json",
    "table.csv": "text/csv",
    "fits.csv": "text/csv",
    "weak.csv": "text/csv",
    "model.csv": "text/csv",
    **{f"figures/{n}.{fmt}": media for n in FIGURES for fmt, media in FORMATS.items()},
}


class SweepRequest(BaseModel):
    """A timing study: the same scene at every rank count and grain count, repeated."""

    model_config = ConfigDict(extra="forbid")

    scene: dict[str, Any] = Field(default_factory=dict, description="engine keys, as for a run")
    ranks: list[Ranks] = Field(default=[1, 2], min_length=1, max_length=16)
    grains: list[int] = Field(default=[200, 400], min_length=1, max_length=16)
    modes: list[str] = Field(
        default=["replicated"], min_length=1, max_length=2, description="parallel.mode values"
    )
    repeats: int = Field(
        default=3, ge=1, le=10, description="runs per point; the table has medians"
    )
    oversubscribe: bool = Field(
        default=True, description="run points with more ranks than cores (marked in the table)"
    )
    box: str = Field(
        default="fixed",
        pattern="^(fixed|scaled)$",
        description="fixed: the scene's box for every grain count; scaled: x and y grow with "
        "sqrt(N / the scene's particles.count), keeping grains per bed area",
    )
    wall_seconds: WallSeconds | None = Field(default=None, description="limit per run")
    label: str = Field(default="", max_length=200)

    @field_validator("ranks", "grains")
    @classmethod
    def _positive_unique(cls, v: list[int]) -> list[int]:
        if any(x < 1 for x in v):
            raise ValueError("every entry must be at least 1")
        return sorted(set(v))

    @field_validator("modes")
    @classmethod
    def _unique(cls, v: list[str]) -> list[str]:
        return list(dict.fromkeys(v))

    @property
    def runs(self) -> int:
        return len(self.ranks) * len(self.grains) * len(self.modes) * self.repeats


@dataclass
class Point:
    mode: str
    grains: int
    ranks: int
    repeat: int
    run_id: str | None = None
    machine: dict[str, Any] = field(default_factory=dict)  # load snapshots: before, after


@dataclass
class Sweep:
    id: str
    owner: str
    label: str
    created: float
    cores: int
    request: dict[str, Any]
    scenes: dict[str, dict[str, Any]]  # "mode/grains" -> the engine's resolved scene
    points: list[Point]
    wall_seconds: float
    steps: dict[str, int]
    status: SweepStatus = SweepStatus.RUNNING
    finished: float | None = None
    message: str = ""
    next: int = 0  # index of the point to queue next
    failures: int = field(default=0)

    @property
    def done(self) -> bool:
        return self.status.finished

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Sweep:
        """A sweep from its row's values (or an older lab's sweep.json), nested parts decoded."""
        points = [Point(**p) for p in data["points"]]
        return cls(**{**data, "points": points, "status": SweepStatus(data["status"])})


SWEEP_COLUMNS = [f.name for f in fields(Sweep)]
SWEEP_JSON = ("request", "scenes", "points", "steps")


def save_sweep(db: sqlite3.Connection, sweep: Sweep, replace: bool = True) -> None:
    """Write the sweep's row (or, with replace=False, only when there is none yet)."""
    row = asdict(sweep)
    values = [json.dumps(row[k]) if k in SWEEP_JSON else row[k] for k in SWEEP_COLUMNS]
    names = ",".join(f'"{k}"' for k in SWEEP_COLUMNS)
    db.execute(
        f"INSERT OR {'REPLACE' if replace else 'IGNORE'} INTO sweeps ({names}) "
        f"VALUES ({','.join('?' for _ in SWEEP_COLUMNS)})",
        [v.value if isinstance(v, SweepStatus) else v for v in values],
    )


def sweep_from_row(row: sqlite3.Row) -> Sweep:
    return Sweep.from_dict(
        {k: json.loads(row[k]) if k in SWEEP_JSON else row[k] for k in SWEEP_COLUMNS}
    )


def scene_for(request: SweepRequest, grains: int, mode: str) -> dict[str, Any]:
    """The request's scene at one grain count and mode (box scaled when asked)."""
    scene = copy.deepcopy(request.scene)
    particles = scene.setdefault("particles", {})
    base = int(particles.get("count", 1))
    particles["count"] = grains
    scene.setdefault("parallel", {})["mode"] = mode
    if request.box == "scaled":
        size = list(scene.setdefault("domain", {}).get("size", [1, 0.1, 0.1]))
        grow = math.sqrt(grains / max(1, base))
        scene["domain"]["size"] = [size[0] * grow, size[1] * grow, size[2]]
    return scene


def samples_of(store: Store, sweep: Sweep) -> list[Sample]:
    """One Sample per finished run of the sweep, with whether another run overlapped it."""
    runs = {r.id: r for r in store.list()}
    out = []
    for pt in sweep.points:
        run = runs.get(pt.run_id or "")
        if run is None or not run.status.finished:
            continue
        timing = run.timing or {}
        per = timing.get("per_rank") or []
        ok = run.status is RunStatus.SUCCEEDED and "wall_seconds" in timing

        def mean(key: str, per: list[dict[str, Any]] = per) -> float | None:
            values = [r[key] for r in per if key in r]
            return sum(values) / len(values) if values else None

        out.append(
            Sample(
                mode=pt.mode,
                ranks=pt.ranks,
                grains=pt.grains,
                repeat=pt.repeat,
                wall_seconds=float(timing["wall_seconds"]) if ok else None,
                compute_seconds=mean("compute_seconds") if ok else None,
                communication_seconds=mean("communication_seconds") if ok else None,
                elapsed_seconds=(run.finished - run.started)
                if ok and run.started and run.finished
                else None,
                status=run.status.value,
                shared=_overlapped(run, runs.values()),
                run_id=run.id,
                **_machine_of(pt, sweep.cores),
                steps=int(timing["steps"]) if ok and "steps" in timing else None,
                **{k: mean(k) if ok else None for k in MODEL_COUNTS},
            )
        )
    return out


def _machine_of(pt: Point, cores: int) -> dict[str, Any]:
    """The load around a point's run: the average before it, the steal and the busy verdict."""
    if "before" not in pt.machine:
        return {}
    before = machine_load.Snapshot.from_dict(pt.machine["before"])
    after = pt.machine.get("after")
    during = machine_load.between(before, machine_load.Snapshot.from_dict(after)) if after else None
    return {
        "load_before": before.load1,
        "steal_pct": during.steal_pct if during else None,
        "busy": machine_load.busy_reason(before, during, pt.ranks, cores),
    }


def _overlapped(run: Run, runs: Any) -> bool:
    if run.started is None or run.finished is None:
        return False
    return any(
        o.id != run.id
        and o.started is not None
        and o.started < run.finished
        and (o.finished is None or o.finished > run.started)
        for o in runs
    )


class SweepManager:
    """Holds the sweeps, queues each one's next run when its previous one ends: on each of the
    runner's rounds (its one thread watches the store for both)."""

    def __init__(self, store: Store, runner: Runner, engine: Engine, settings: Settings) -> None:
        self.store = store
        self.runner = runner
        self.engine = engine
        self.settings = settings
        self.dir = settings.var_dir / "sweeps"  # each sweep's final table and downloads
        self.dir.mkdir(parents=True, exist_ok=True)
        self._lock = threading.RLock()
        with store.db() as db:
            rows = db.execute("SELECT * FROM sweeps ORDER BY created, rowid").fetchall()
        self._sweeps: dict[str, Sweep] = {}
        for row in rows:
            sweep = sweep_from_row(row)
            self._sweeps[sweep.id] = sweep
        runner.each_round(self.advance)

    # requests
    def submit(self, owner: str, req: SweepRequest) -> tuple[Sweep | None, list[FieldError]]:
        errors = self._limits(owner, req)
        if errors:
            return None, errors
        s = self.settings
        top = max(req.ranks)
        scenes, steps, walls = {}, {}, []
        for mode in req.modes:
            for grains in req.grains:
                where = f"grains={grains}, mode={mode}"
                run_req = RunRequest(
                    scene=scene_for(req, grains, mode),
                    ranks=top,
                    oversubscribe=req.oversubscribe,
                    wall_seconds=req.wall_seconds,
                )
                accepted, errs = check_request(run_req, self.engine, s)
                if accepted is None:
                    errors += [
                        FieldError(field=e.field, message=f"{where}: {e.message}") for e in errs
                    ]
                    continue
                scenes[f"{mode}/{grains}"] = accepted.scene
                steps[f"{mode}/{grains}"] = accepted.plan.steps
                walls.append(accepted.wall_seconds)
        if errors:
            return None, errors
        points = [
            Point(mode, grains, ranks, k)
            for k in range(req.repeats)  # repeats interleaved: slow spells spread over points
            for mode in req.modes
            for grains in req.grains
            for ranks in req.ranks
        ]
        sweep = Sweep(
            id=uuid.uuid4().hex,
            owner=owner,
            label=req.label,
            created=time.time(),
            cores=s.cores,
            request=req.model_dump(),
            scenes=scenes,
            points=points,
            wall_seconds=min(walls),
            steps=steps,
        )
        with self._lock:
            self._sweeps[sweep.id] = sweep
            self._save(sweep)
            self._advance(sweep)
        return sweep, []

    def _limits(self, owner: str, req: SweepRequest) -> list[FieldError]:
        errors = []
        if req.runs > MAX_RUNS:
            errors.append(
                FieldError(
                    field="repeats",
                    message=f"{req.runs} runs (ranks x grains x modes x repeats); "
                    f"a sweep may have at most {MAX_RUNS}",
                )
            )
        if any(not sw.done and sw.owner == owner for sw in self.list(owner)):
            errors.append(
                FieldError(
                    field="-",
                    message=f"{owner} already has a sweep running; wait for it or cancel it",
                )
            )
        return errors

    def get(self, sweep_id: str) -> Sweep | None:
        with self._lock:
            return self._sweeps.get(sweep_id)

    def list(self, owner: str | None = None) -> list[Sweep]:
        with self._lock:
            return sorted(
                (s for s in self._sweeps.values() if owner is None or s.owner == owner),
                key=lambda s: s.created,
            )

    def cancel(self, sweep_id: str, who: str) -> None:
        with self._lock:
            sweep = self._sweeps[sweep_id]
            if sweep.done:
                return
            self._finish(sweep, SweepStatus.CANCELLED, f"cancelled by {who}")
            current = self._current(sweep)
            if current is not None:
                self.runner.cancel(current, who)

    def table(self, sweep: Sweep) -> Table:
        """The table so far (every finished run), or the one kept when the sweep ended."""
        kept = self.dir / sweep.id / "table.json"
        if sweep.done and kept.exists():
            return table_from_dict(json.loads(kept.read_text()))
        return build_table(
            samples_of(self.store, sweep), sweep.cores, sweep.request.get("box", "fixed")
        )

    def file(self, sweep: Sweep, name: str) -> Path:
        """The download `name` of SWEEP_FILES: made from the table now, kept once it is final."""
        folder = self.dir / sweep.id / "exports"
        dest = folder / name.replace("/", "_")
        if sweep.done and dest.exists():
            return dest
        folder.mkdir(parents=True, exist_ok=True)
        table = self.table(sweep)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".part-")
        os.close(fd)
        try:
            write_sweep_file(table, name, Path(tmp), note=_note(sweep))
            os.replace(tmp, dest)
        finally:
            Path(tmp).unlink(missing_ok=True)
        return dest

    # the rounds
    def advance(self) -> None:
        """Queue the next run of each sweep whose current run has ended."""
        with self._lock:
            for sweep in list(self._sweeps.values()):
                if not sweep.done:
                    self._advance(sweep)

    def _current(self, sweep: Sweep) -> str | None:
        return sweep.points[sweep.next - 1].run_id if sweep.next > 0 else None

    def _advance(self, sweep: Sweep) -> None:
        """Queue the next point once the current one has ended; call with the lock held."""
        current = self._current(sweep)
        if current is not None:
            run = self.store.get(current)
            if run is not None and not run.status.finished:
                return
            pt = sweep.points[sweep.next - 1]
            if "after" not in pt.machine and (now := machine_load.snapshot()):
                pt.machine["after"] = now.to_dict()
            if run is None or run.status is not RunStatus.SUCCEEDED:
                sweep.failures += 1
        if sweep.next >= len(sweep.points):
            failed = sweep.failures
            status = SweepStatus.FAILED if failed == len(sweep.points) else SweepStatus.SUCCEEDED
            message = f"{len(sweep.points) - failed} of {len(sweep.points)} runs timed"
            self._finish(sweep, status, message)
            return
        pt = sweep.points[sweep.next]
        run = Run(
            id=uuid.uuid4().hex,
            owner=sweep.owner,
            label=f"sweep {sweep.id[:8]}: {pt.grains} grains, {pt.mode}, {pt.ranks} ranks, "
            f"repeat {pt.repeat + 1}",
            status=RunStatus.QUEUED,
            ranks=pt.ranks,
            mode=pt.mode,
            oversubscribe=pt.ranks > sweep.cores,
            wall_seconds=sweep.wall_seconds,
            scene=sweep.scenes[f"{pt.mode}/{pt.grains}"],
            created=time.time(),
            steps=sweep.steps[f"{pt.mode}/{pt.grains}"],
            sweep_id=sweep.id,
        )
        if before := machine_load.snapshot():
            pt.machine = {"before": before.to_dict()}
        # the run and the sweep's step to it in one transaction: a crash between them would
        # queue the point twice on restart; a write refused leaves the sweep where it was
        kept = pt.run_id, sweep.next, sweep.message
        pt.run_id = run.id
        sweep.next += 1
        sweep.message = f"{sweep.next - 1} of {len(sweep.points)} runs done"
        try:
            self.store.add(run, also=lambda db: save_sweep(db, sweep))
        except Exception:
            pt.run_id, sweep.next, sweep.message = kept
            raise
        self.runner.wake()

    def _finish(self, sweep: Sweep, status: SweepStatus, message: str) -> None:
        sweep.status, sweep.message, sweep.finished = status, message, time.time()
        table = build_table(
            samples_of(self.store, sweep), sweep.cores, sweep.request.get("box", "fixed")
        )
        folder = self.dir / sweep.id
        folder.mkdir(parents=True, exist_ok=True)
        _atomic_write(folder / "table.json", json.dumps(table.to_dict(), indent=1))
        self._save(sweep)

    def _save(self, sweep: Sweep) -> None:
        with self.store.db() as db:
            save_sweep(db, sweep)


def _note(sweep: Sweep) -> str:
    return f"Sweep {sweep.id[:8]}, {sweep.request['repeats']} repeat(s) per point."


def table_from_dict(data: dict[str, Any]) -> Table:
    return Table(
        cores=data["cores"],
        rows=data["rows"],
        fits=data["fits"],
        weak=data["weak"],
        summary=data["summary"],
        failed=data["failed"],
        models=data.get("models", []),
        suggestions=data.get("suggestions", []),
    )


def write_sweep_file(table: Table, name: str, dest: Path, note: str = "") -> None:
    """One of SWEEP_FILES from a table."""
    if name == "table.json":
        dest.write_text(json.dumps(table.to_dict(), indent=1))
    elif name == "table.csv":
        dest.write_text(table.rows_csv())
    elif name == "fits.csv":
        dest.write_text(table.fits_csv())
    elif name == "weak.csv":
        dest.write_text(table.weak_csv())
    elif name == "model.csv":
        dest.write_text(table.model_csv())
    else:
        stem, fmt = name.removeprefix("figures/").rsplit(".", 1)
        write_figure(table, stem, dest, fmt, note)


def _atomic_write(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".part-")
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, path)
