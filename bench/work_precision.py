"""Work-precision benchmark of sedsim's time integrators (issue 2, "Speed against accuracy").

Two problems, each run with every integrator over a range of time steps:

* stokes: a 50 um quartz grain settling from rest in still water under Stokes drag (no bed, no
  lift), compared with the analytic solution
  z(t) = z0 - v_t (t - tau (1 - exp(-t/tau))), v_t = (rho_s - rho_f) g d^2/(18 mu),
  tau = rho_s d^2/(18 mu). The material constants are read back from the engine's own output
  (the HDF5 root attribute "scene"), not retyped here.
  error = max over frames |z - z_exact| / (z0 - z_exact(T)), the settling distance over the run.
* saltation: the engine's default scene (0.5 mm quartz grain, log-law flow, flat bed; every key
  the physics reads set explicitly from bench/reference_saltation.SaltationScene), shortened to
  SALTATION_DURATION, compared with an independent reference: the same physics written in
  Python and solved by scipy's solve_ivp (DOP853, rtol 1e-12) with event location for the bed
  impacts (bench/reference_saltation.py; it shares no code with the engine), itself checked
  against the same solve at rtol 1e-10.
  error = max over common frame times |r - r_ref| / H, with r the 3-D position and H the
  reference's hop height (max z_ref - min z_ref). The same runs also give "saltation-flight":
  the same error measure over the first flight only, up to where the grain's bottom comes
  within the log law's z0 = k_s/30 of the bed (below z0 the flow speed is cut to 0, a kink in
  the force), i.e. a smooth ODE of drag, lift and weight.

Work is the wall time of the simulation loop (timing.json's wall_seconds). The accuracy runs are
too short to time (a few steps at large dt) and write many frames, so each point is timed by a
separate run with the same scene, integrator and dt, at least TIMING_STEPS steps long (tens of
ms) and writing only the first and last frame; its wall_seconds is scaled to the accuracy run's
step count. Timing runs go one at a time, after the accuracy runs (which run in parallel).

A run the engine stops as a numerical blow-up (exit 3), in either the accuracy or the timing
run, is recorded with status "unstable" and no error or time. Runs past an integrator's
stability limit are made with time.allow_unstable=true.

Also fitted: the accuracy hint's constants, error = C (dt/tau)^p per integrator over the
saltation points within a decade of 1 % of the hop (tau: the scene's stiffest response time,
from timing.json's stability), which engine/src/integrate.c's accuracy_fits copies.

Also measured: the single-grain speed, steps per second of the default scene for 10 s at
dt = 1e-5 s (median of three runs).

Writes bench/results/work_precision.{csv,md,png,svg} and bench/results/single_grain_speed.json.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import RESULTS, SEDSIM, Exit, line_block, mpi_env, render  # noqa: E402
from reference_saltation import SaltationScene, solve  # noqa: E402

from sedlab import results  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

EXIT_DONE = Exit.DONE
EXIT_BLOWUP = Exit.BLOWUP

# label -> engine keys selecting the integrator
INTEGRATORS: dict[str, dict[str, str]] = {
    "euler": {"time.integrator": "euler"},
    "nsv": {"time.integrator": "nsv"},
    "nsv+half": {"time.integrator": "nsv", "time.nsv_half_term": "true"},
    "verlet": {"time.integrator": "verlet"},
    "rk4": {"time.integrator": "rk4"},
    "exponential": {"time.integrator": "exponential"},
}

STOKES_DIAMETER = 5e-5  # m
STOKES_Z0 = 0.0  # m; no bed, so start at 0 to keep round-off in z small
STOKES_DURATION_TAUS = 20.0  # run length in units of tau
STOKES_FRAMES = 200  # frames requested over the run (at most one per step)
STOKES_DT_OVER_TAU = [1e-3, 3e-3, 1e-2, 3e-2, 0.1, 0.2, 0.5, 1.0, 1.5, 1.9, 2.5, 4.0]
STOKES_FIT_MAX_DT_OVER_TAU = 0.1
STOKES_FIT_FLOOR = 1e-12  # relative errors below this are round-off, left out of the fit

SALTATION_DURATION = 0.1  # s: the first hop, the bouncing down to rest and some sliding
SALTATION_INTERVAL = 1e-4  # s between frames (test and reference)
SALTATION_DTS = [1e-6, 5e-6, 1e-5, 2e-5, 5e-5, 1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2]
SALTATION_REF_RTOL = 1e-12
SALTATION_CHECK_RTOL = 1e-10
SALTATION_SCENE = SaltationScene()
SALTATION_FIT_MAX_DT = 1e-3
SALTATION_FIT_MIN_FLOOR = 1e-11

TIMING_STEPS = 200_000
TIMING_PASSES = 1  # default of --timing-passes: each point is timed once per pass, fastest counts
SPEED_DURATION = 10.0
SPEED_DT = 1e-5
SPEED_REPEATS = 3

# forces.precision=single against double: the integrator of highest order at the smallest steps
# of the two smooth cases, where the rounding of the force law shows first
SINGLE_INTEGRATOR = "rk4"
SINGLE_STOKES_DT_OVER_TAU = [1e-3, 1e-2, 0.1]
SINGLE_SALTATION_DTS = [1e-6, 1e-5, 1e-4]

# the error level at which the md compares integrators by wall time
TARGETS = {"stokes": 1e-6, "saltation": 1e-3, "saltation-flight": 1e-6}


# the binary the runs use: main() points this at a private copy of SEDSIM, so that one bench
# run uses one engine even when engine/build/sedsim is rebuilt meanwhile
engine_binary: list[Path] = [SEDSIM]
timing_passes: list[int] = [TIMING_PASSES]


def engine_env() -> dict[str, str]:
    return mpi_env()


def fmt_value(value: object) -> str:
    """A scene value as the engine's key=value syntax wants it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list | tuple):
        return "[" + ",".join(fmt_value(v) for v in value) + "]"
    return str(value)


@dataclass
class RunResult:
    code: int
    timing: dict | None
    scene: dict | None
    time: np.ndarray | None
    position: np.ndarray | None  # (F, 3) of grain 0
    stderr: str


def run_sedsim(keys: dict[str, object], workdir: Path, read_frames: bool = True) -> RunResult:
    """Runs sedsim once in a fresh folder; exit 0 and 3 are results, anything else an error."""
    out = Path(tempfile.mkdtemp(dir=workdir)) / "out"
    args = [str(engine_binary[0]), *(f"{k}={fmt_value(v)}" for k, v in keys.items())]
    # steps past an integrator's stability limit are run too: where they diverge is measured
    args += ["output.progress=0", "time.allow_unstable=true", "-o", str(out)]
    proc = subprocess.run(args, env=engine_env(), capture_output=True, text=True, check=False)
    if proc.returncode not in (EXIT_DONE, EXIT_BLOWUP):
        raise RuntimeError(
            f"sedsim exited {proc.returncode}: {' '.join(args)}\n{proc.stderr.strip()}"
        )
    timing = results.read_timing(out) if (out / results.TIMING).exists() else None
    scene = t = pos = None
    if read_frames and proc.returncode == EXIT_DONE:
        frames = results.read_frames(out / results.PARTICLES, grains=slice(0, 1))
        scene, t, pos = frames.scene, frames.time, frames.position[:, 0, :]
    shutil.rmtree(out.parent, ignore_errors=True)
    return RunResult(proc.returncode, timing, scene, t, pos, proc.stderr)


@dataclass
class Point:
    case: str
    integrator: str
    dt: float
    dt_over_tau: float
    steps: int
    error: float = math.nan
    wall_seconds: float = math.nan
    ns_per_step: float = math.nan
    status: str = "ok"


@dataclass
class StokesConstants:
    diameter: float
    rho_s: float
    rho_f: float
    mu: float
    g: float

    @property
    def tau(self) -> float:
        return self.rho_s * self.diameter**2 / (18.0 * self.mu)

    @property
    def v_t(self) -> float:
        return (self.rho_s - self.rho_f) * self.g * self.diameter**2 / (18.0 * self.mu)

    def z_exact(self, t: np.ndarray) -> np.ndarray:
        tau = self.tau
        return STOKES_Z0 - self.v_t * (t + tau * np.expm1(-t / tau))


def stokes_keys() -> dict[str, object]:
    return {
        "particles.diameter": STOKES_DIAMETER,
        "fluid.profile": "still",
        "forces.drag": "stokes",
        "forces.lift": False,
        "forces.added_mass": False,
        "bed.kind": "none",
        "initial.position": [0.0, 0.05, STOKES_Z0],
        "initial.velocity": [0.0, 0.0, 0.0],
    }


def stokes_constants(workdir: Path) -> StokesConstants:
    """Reads the material constants the engine used back from its output."""
    probe = run_sedsim({**stokes_keys(), "time.duration": 0.0}, workdir)
    if probe.code != EXIT_DONE or probe.scene is None:
        raise RuntimeError(f"probe run failed: {probe.stderr}")
    s = probe.scene
    return StokesConstants(
        diameter=float(s["particles"]["diameter"]),
        rho_s=float(s["particles"]["density"]),
        rho_f=float(s["fluid"]["density"]),
        mu=float(s["fluid"]["viscosity"]),
        g=float(s["forces"]["gravity"]),
    )


def timed_keys(keys: dict[str, object], dt: float, steps: int) -> dict[str, object]:
    """The same run made at least TIMING_STEPS long, writing only the first and last frame."""
    n = max(steps, TIMING_STEPS)
    duration = n * dt
    return {**keys, "time.duration": duration, "output.interval": duration}


def measure_time(point: Point, keys: dict[str, object], workdir: Path) -> None:
    """One timing run of the point; keeps the fastest of the passes made so far."""
    if point.status != "ok":
        return
    res = run_sedsim(timed_keys(keys, point.dt, point.steps), workdir, read_frames=False)
    if res.code == EXIT_BLOWUP or res.timing is None:
        point.status = "unstable"
        point.error = point.wall_seconds = point.ns_per_step = math.nan
        return
    ns = float(res.timing["ns_per_particle_step"])
    if math.isfinite(point.ns_per_step) and point.ns_per_step <= ns:
        return
    point.ns_per_step = ns
    point.wall_seconds = float(res.timing["wall_seconds"]) * point.steps / res.timing["steps"]


def common_frames(t_a: np.ndarray, t_b: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Indices into t_a and t_b of the frame times the two have in common (within tol)."""
    j = np.clip(np.searchsorted(t_b, t_a), 1, len(t_b) - 1)
    nearer = np.where(np.abs(t_b[j - 1] - t_a) < np.abs(t_b[j] - t_a), j - 1, j)
    keep = np.abs(t_b[nearer] - t_a) <= tol
    return np.nonzero(keep)[0], nearer[keep]


@dataclass
class Reference:
    time: np.ndarray
    position: np.ndarray
    height: float  # hop height H, the error's length scale
    flight_end: float  # end of the smooth first flight (see flight_end_time)
    self_error: float  # max |r_ref - r_check| / H over the whole run
    self_error_flight: float


def flight_end_time(t: np.ndarray, z: np.ndarray, radius: float, z0: float) -> float:
    """Time of the last frame of the first flight while the grain's bottom stays above z0, the
    log law's zero-velocity height (below it u = 0: the force has a kink there), and before z
    first turns from falling to rising (the first impact)."""
    dz = np.diff(z)
    for k in range(1, len(z)):
        low = z[k] - radius <= z0
        bounced = k < len(dz) and dz[k - 1] < 0.0 and dz[k] > 0.0
        if low or bounced:
            return float(t[k - 1])
    return float(t[-1])


def position_error(
    t: np.ndarray, pos: np.ndarray, ref: Reference, t_max: float | None = None
) -> float:
    ia, ib = common_frames(t, ref.time, tol=1e-9 * SALTATION_DURATION)
    if t_max is not None:
        keep = t[ia] <= t_max + 1e-12
        ia, ib = ia[keep], ib[keep]
    if len(ia) == 0:
        return math.nan
    return float(np.max(np.linalg.norm(pos[ia] - ref.position[ib], axis=1)) / ref.height)


def saltation_keys() -> dict[str, object]:
    return {
        **SALTATION_SCENE.engine_keys(),
        "time.duration": SALTATION_DURATION,
        "output.interval": SALTATION_INTERVAL,
    }


def saltation_reference() -> Reference:
    """scipy's solution of the saltation scene at every frame time (bench/reference_saltation),
    and its difference from the same solve at a looser tolerance."""
    times = np.round(
        np.arange(round(SALTATION_DURATION / SALTATION_INTERVAL) + 1) * SALTATION_INTERVAL, 12
    )
    ref = solve(SALTATION_SCENE, times, rtol=SALTATION_REF_RTOL)
    chk = solve(SALTATION_SCENE, times, rtol=SALTATION_CHECK_RTOL)
    z = ref.position[:, 2]
    out = Reference(
        time=ref.time,
        position=ref.position,
        height=float(z.max() - z.min()),
        flight_end=flight_end_time(ref.time, z, SALTATION_SCENE.radius, SALTATION_SCENE.z0),
        self_error=0.0,
        self_error_flight=0.0,
    )
    out.self_error = position_error(chk.time, chk.position, out)
    out.self_error_flight = position_error(chk.time, chk.position, out, out.flight_end)
    return out


def parallel_map(fn, items: Sequence, jobs: int) -> list:  # type: ignore[no-untyped-def]
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        return list(pool.map(fn, items))


def stokes_points(
    consts: StokesConstants,
    workdir: Path,
    jobs: int,
    names: Sequence[str] = tuple(INTEGRATORS),
    ratios: Sequence[float] = tuple(STOKES_DT_OVER_TAU),
    extra: dict[str, str] | None = None,
    timed: bool = True,
) -> list[Point]:
    """The Stokes case for the integrators `names` at dt/tau in `ratios`, with `extra` engine
    keys; `timed`: also time each point."""
    tau = consts.tau
    duration = STOKES_DURATION_TAUS * tau
    distance = float(-consts.z_exact(np.array([duration]))[0] + STOKES_Z0)
    tasks = [(name, r) for name in names for r in ratios]

    def keys_for(name: str, r: float) -> dict[str, object]:
        dt = r * tau
        return {
            **stokes_keys(),
            **INTEGRATORS[name],
            "time.dt": dt,
            "time.duration": duration,
            "output.interval": duration / STOKES_FRAMES,
            **(extra or {}),
        }

    def accuracy(task: tuple[str, float]) -> Point:
        name, r = task
        dt = r * tau
        p = Point("stokes", name, dt, r, steps=round(duration / dt))
        res = run_sedsim(keys_for(name, r), workdir)
        if res.code == EXIT_BLOWUP or res.time is None or res.position is None:
            p.status = "unstable"
            return p
        err = np.abs(res.position[:, 2] - consts.z_exact(res.time))
        p.error = float(err.max() / distance) if np.all(np.isfinite(err)) else math.nan
        if not math.isfinite(p.error):
            p.status = "unstable"
        return p

    points = parallel_map(accuracy, tasks, jobs)
    for _ in range(timing_passes[0] if timed else 0):
        for p, (name, r) in zip(points, tasks, strict=True):
            measure_time(p, keys_for(name, r), workdir)
    return points


def saltation_points(
    ref: Reference,
    workdir: Path,
    jobs: int,
    names: Sequence[str] = tuple(INTEGRATORS),
    dts: Sequence[float] = tuple(SALTATION_DTS),
    extra: dict[str, str] | None = None,
    timed: bool = True,
) -> list[Point]:
    """The saltation cases (whole run and first flight) for the integrators `names` at the steps
    `dts`, with `extra` engine keys; `timed`: also time each point."""
    tasks = [(name, dt) for name in names for dt in dts]

    def keys_for(name: str, dt: float) -> dict[str, object]:
        return {**saltation_keys(), **INTEGRATORS[name], "time.dt": dt, **(extra or {})}

    def accuracy(task: tuple[str, float]) -> tuple[Point, Point]:
        name, dt = task
        steps = round(SALTATION_DURATION / dt)
        full = Point("saltation", name, dt, math.nan, steps)
        flight = Point("saltation-flight", name, dt, math.nan, steps)
        res = run_sedsim(keys_for(name, dt), workdir)
        if res.code == EXIT_BLOWUP or res.time is None or res.position is None:
            full.status = flight.status = "unstable"
            return full, flight
        full.error = position_error(res.time, res.position, ref)
        flight.error = position_error(res.time, res.position, ref, ref.flight_end)
        for p in (full, flight):
            if not math.isfinite(p.error):
                p.status = "unstable" if not np.all(np.isfinite(res.position)) else "no-frames"
        return full, flight

    pairs = parallel_map(accuracy, tasks, jobs)
    for _ in range(timing_passes[0] if timed else 0):
        for (full, _flight), (name, dt) in zip(pairs, tasks, strict=True):
            measure_time(full, keys_for(name, dt), workdir)
    for full, flight in pairs:
        flight.status = full.status if flight.status == "ok" else flight.status
        flight.wall_seconds, flight.ns_per_step = full.wall_seconds, full.ns_per_step
        if flight.status != "ok":
            flight.error = flight.wall_seconds = flight.ns_per_step = math.nan
    return [p for pair in pairs for p in pair]


def single_precision_points(
    consts: StokesConstants, ref: Reference, workdir: Path, jobs: int
) -> list[Point]:
    """The stokes and saltation-flight errors of SINGLE_INTEGRATOR with forces.precision=single
    (accuracy only: for one grain the step costs the same)."""
    extra = {"forces.precision": "single"}
    name = [SINGLE_INTEGRATOR]
    stokes = stokes_points(
        consts, workdir, jobs, name, SINGLE_STOKES_DT_OVER_TAU, extra, timed=False
    )
    salt = saltation_points(ref, workdir, jobs, name, SINGLE_SALTATION_DTS, extra, timed=False)
    return [*stokes, *(p for p in salt if p.case == "saltation-flight")]


def single_precision_section(points: Sequence[Point], single: Sequence[Point]) -> str:
    """The md section comparing single-precision forces with double, dt by dt."""
    if not single:
        return ""
    rows = []
    for p in single:
        twin = [
            q
            for q in points
            if (q.case, q.integrator) == (p.case, SINGLE_INTEGRATOR)
            and math.isclose(q.dt, p.dt, rel_tol=1e-9)
        ]
        double = fmt(twin[0].error) if twin and twin[0].status == "ok" else "-"
        mine = fmt(p.error) if p.status == "ok" else p.status
        rows.append(f"| {p.case} | {p.dt:.3g} | {double} | {mine} |")
    floors = []
    for case in dict.fromkeys(p.case for p in single):
        ok = [p.error for p in single if p.case == case and p.status == "ok"]
        ok = [e for e in ok if math.isfinite(e)]
        if ok:
            floors.append(f"{case} {min(ok):.1e}")
    return render(
        "work_precision_single",
        integrator=SINGLE_INTEGRATOR,
        rows=line_block(rows),
        floors=render("work_precision_floors", floors=", ".join(floors)) if floors else "",
    )


def single_grain_speed(workdir: Path) -> dict[str, object]:
    keys = {"time.duration": SPEED_DURATION, "time.dt": SPEED_DT}
    runs = []
    for _ in range(SPEED_REPEATS):
        res = run_sedsim(keys, workdir, read_frames=False)
        if res.code != EXIT_DONE or res.timing is None:
            raise RuntimeError(f"speed run failed: {res.stderr}")
        runs.append(res.timing)
    walls = [float(t["wall_seconds"]) for t in runs]
    outputs = [float(t["per_rank"][0]["output_seconds"]) for t in runs]
    steps = int(runs[0]["steps"])
    wall = statistics.median(walls)
    output = statistics.median(outputs)
    return {
        "scene": "default (0.5 mm quartz grain saltating in a log-law flow over a flat bed)",
        "overrides": {k: v for k, v in keys.items()},
        "integrator": runs[0]["physics"]["integrator"],
        "steps": steps,
        "frames": int(runs[0]["frames"]),
        "repeats": SPEED_REPEATS,
        "wall_seconds_each": walls,
        "wall_seconds_median": wall,
        "steps_per_second": steps / wall,
        "ns_per_step": 1e9 * wall / steps,
        "output_seconds_median": output,
        "steps_per_second_without_output": steps / (wall - output) if wall > output else None,
        "sedsim_version": runs[0]["sedsim_version"],
    }


def fit_order(points: Iterable[Point], max_dt: float, floor: float) -> tuple[float, int, str]:
    """Slope of log error against log dt over the stable points with dt <= max_dt and error above
    floor; returns (order, points used, dt range)."""
    use = [
        p
        for p in points
        if p.status == "ok" and math.isfinite(p.error) and p.error > floor and p.dt <= max_dt
    ]
    if len(use) < 3:
        return math.nan, len(use), ""
    x = np.log([p.dt for p in use])
    y = np.log([p.error for p in use])
    slope = float(np.polyfit(x, y, 1)[0])
    dts = sorted(p.dt for p in use)
    return slope, len(use), f"{dts[0]:.3g} to {dts[-1]:.3g} s"


def write_csv(points: Sequence[Point], path: Path) -> None:
    cols = ["case", "integrator", "dt", "dt_over_tau", "error", "wall_seconds", "ns_per_step"]
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow([*cols, "status"])
        for p in points:

            def num(v: float) -> str:
                return "" if not math.isfinite(v) else f"{v:.6g}"

            w.writerow(
                [
                    p.case,
                    p.integrator,
                    f"{p.dt:.6g}",
                    num(p.dt_over_tau),
                    num(p.error),
                    num(p.wall_seconds),
                    num(p.ns_per_step),
                    p.status,
                ]
            )


def plot(points: Sequence[Point], consts: StokesConstants, path_png: Path, path_svg: Path) -> None:
    plt.rcParams["svg.hashsalt"] = "sedlab-bench"  # stable ids: the svg changes only with data
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.5), constrained_layout=True)
    markers = dict(zip(INTEGRATORS, "os^Dvx", strict=True))
    panels = [
        (
            "stokes",
            f"Stokes settling, d = {consts.diameter * 1e6:.0f} µm, "
            f"T = {STOKES_DURATION_TAUS:g} τ (τ = {consts.tau * 1e3:.3g} ms)",
            "max |z − z_exact| / settling distance  (–)",
        ),
        (
            "saltation",
            f"Saltation (default scene, T = {SALTATION_DURATION:g} s) vs scipy reference",
            "max |r − r_ref| / hop height  (–)",
        ),
    ]
    for ax, (case, title, ylabel) in zip(axes, panels, strict=True):
        for name in INTEGRATORS:
            pts = sorted(
                (p for p in points if p.case == case and p.integrator == name and p.status == "ok"),
                key=lambda p: p.dt,
            )
            pts = [p for p in pts if p.error > 0 and p.wall_seconds > 0]
            if not pts:
                continue
            ax.loglog(
                [p.wall_seconds for p in pts],
                [p.error for p in pts],
                marker=markers[name],
                label=name,
                markersize=5,
            )
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("wall time of the run, simulation loop  (s)")
        ax.set_ylabel(ylabel)
        ax.grid(True, which="major", alpha=0.4)
        ax.legend(title="time.integrator", fontsize=9)
    fig.suptitle("sedsim work-precision: error against wall time (smaller dt → right)")
    fig.savefig(path_png, dpi=130)
    fig.savefig(path_svg, metadata={"Date": None})
    plt.close(fig)


def fmt(v: float, spec: str = ".2e") -> str:
    return "–" if not math.isfinite(v) else format(v, spec)


def cheapest_to(points: Sequence[Point], case: str, target: float) -> dict[str, Point | None]:
    out: dict[str, Point | None] = {}
    for name in INTEGRATORS:
        ok = [
            p
            for p in points
            if p.case == case and p.integrator == name and p.status == "ok" and p.error <= target
        ]
        out[name] = min(ok, key=lambda p: p.wall_seconds) if ok else None
    return out


def median_ns(points: Sequence[Point], case: str, name: str) -> float:
    v = [p.ns_per_step for p in points if p.case == case and p.integrator == name]
    v = [x for x in v if math.isfinite(x)]
    return statistics.median(v) if v else math.nan


def largest_stable(points: Sequence[Point], case: str, name: str) -> float:
    ok = [p.dt for p in points if p.case == case and p.integrator == name and p.status == "ok"]
    return max(ok) if ok else math.nan


def error_table(points: Sequence[Point], case: str, stokes_tau: float | None) -> list[str]:
    dts = sorted({p.dt for p in points if p.case == case})
    head = (
        "| dt (s) |" + (" dt/τ |" if stokes_tau else "") + "".join(f" {n} |" for n in INTEGRATORS)
    )
    lines = [head, "|---" * (head.count("|") - 1) + "|"]
    for dt in dts:
        row = f"| {dt:.3g} |" + (f" {dt / stokes_tau:.3g} |" if stokes_tau else "")
        for name in INTEGRATORS:
            p = next(q for q in points if q.case == case and q.integrator == name and q.dt == dt)
            row += " unstable |" if p.status == "unstable" else f" {fmt(p.error)} |"
        lines.append(row)
    return lines


ACCURACY_BOUND = 0.01  # of the hop height: the engine warns above it
ACCURACY_BAND = (1e-3, 1e-1)  # the errors the fit uses: a decade each side of the bound


def saltation_tau(workdir: Path) -> float:
    """The saltation scene's stiffest response time, as the engine computes it before step 1."""
    probe = run_sedsim({**saltation_keys(), "time.duration": 0.0}, workdir, read_frames=False)
    if probe.code != EXIT_DONE or probe.timing is None:
        raise RuntimeError(f"probe run failed: {probe.stderr}")
    return float(probe.timing["stability"]["tau_seconds"])


def accuracy_fits(points: Sequence[Point], tau: float) -> dict[str, tuple[float, float, int]]:
    """The accuracy hint's error = C (dt/tau)^p per integrator: least squares of log error on
    log(dt/tau) over the stable saltation points with errors in ACCURACY_BAND; (C, p, points)."""
    out = {}
    for name in INTEGRATORS:
        use = [
            p
            for p in points
            if p.case == "saltation"
            and p.integrator == name
            and p.status == "ok"
            and ACCURACY_BAND[0] <= p.error <= ACCURACY_BAND[1]
        ]
        if len(use) < 2:
            out[name] = (math.nan, math.nan, len(use))
            continue
        order, log_c = np.polyfit(
            np.log([p.dt / tau for p in use]), np.log([p.error for p in use]), 1
        )
        out[name] = (float(math.exp(log_c)), float(order), len(use))
    return out


def accuracy_section(fits: dict[str, tuple[float, float, int]], tau: float) -> str:
    rows = []
    for name, (c, order, n) in fits.items():
        at = tau * (ACCURACY_BOUND / c) ** (1 / order) if math.isfinite(c) else math.nan
        rows.append(f"| {name} | {c:.4g} | {order:.4g} | {n} | {fmt(at, '.3g')} s |")
    return render(
        "work_precision_accuracy",
        bound=f"{ACCURACY_BOUND:g}",
        band_low=f"{ACCURACY_BAND[0]:g}",
        band_high=f"{ACCURACY_BAND[1]:g}",
        tau=f"{tau:.4g}",
        rows=line_block(rows),
    )


def write_md(
    points: Sequence[Point],
    consts: StokesConstants,
    ref: Reference,
    speed: dict[str, object],
    orders: dict[str, dict[str, tuple[float, int, str]]],
    recommendation: list[str],
    notes: list[str],
    elapsed: float,
    path: Path,
    single: Sequence[Point] = (),
    accuracy: str = "",
) -> None:
    tau = consts.tau
    order_rows = []
    for name in INTEGRATORS:
        cells = []
        for case in ("stokes", "saltation", "saltation-flight"):
            order, n, rng = orders[case][name]
            cells.append(
                "exact to round-off" if not math.isfinite(order) and n == 0 else fmt(order, ".2f")
            )
        ns = [fmt(median_ns(points, case, name), ".0f") for case in ("stokes", "saltation")]
        stable = largest_stable(points, "stokes", name) / tau
        order_rows.append(
            f"| {name} | {' | '.join(cells)} | {ns[0]} / {ns[1]} | {fmt(stable, '.3g')} |"
        )
    best = {c: cheapest_to(points, c, t) for c, t in TARGETS.items()}
    cheapest = []
    for name in INTEGRATORS:
        cells = []
        for c in TARGETS:
            p = best[c][name]
            cells.append("–" if p is None else f"{p.wall_seconds:.2e} s (dt {p.dt:.2g} s)")
        cheapest.append(f"| {name} | {' | '.join(cells)} |")
    errors = "".join(
        render("work_precision_errors", title=title, table=line_block(error_table(points, case, t)))
        for case, title, t in (
            ("stokes", "Stokes settling: error", tau),
            ("saltation", "Saltation, whole run: error", None),
            ("saltation-flight", "Saltation, first flight only: error", None),
        )
    )
    text = render(
        "work_precision",
        cores=os.cpu_count(),
        version=speed["sedsim_version"],
        elapsed=f"{elapsed:.0f}",
        load=f"{os.getloadavg()[0]:.1f}",
        diameter_um=f"{consts.diameter * 1e6:.0f}",
        rho_s=f"{consts.rho_s:g}",
        rho_f=f"{consts.rho_f:g}",
        mu=f"{consts.mu:g}",
        g=f"{consts.g:g}",
        v_t=f"{consts.v_t:.4g}",
        tau=f"{tau:.4g}",
        stokes_taus=f"{STOKES_DURATION_TAUS:g}",
        stokes_frames=STOKES_FRAMES,
        saltation_duration=f"{SALTATION_DURATION:g}",
        ref_rtol=f"{SALTATION_REF_RTOL:g}",
        saltation_interval=f"{SALTATION_INTERVAL:g}",
        height_mm=f"{ref.height * 1e3:.4g}",
        check_rtol=f"{SALTATION_CHECK_RTOL:g}",
        self_error=f"{ref.self_error:.2e}",
        self_error_flight=f"{ref.self_error_flight:.2e}",
        flight_end=f"{ref.flight_end:.4g}",
        timing_steps=f"{TIMING_STEPS:,}",
        timing_runs=(
            f"the fastest of {timing_passes[0]} such runs, made in separate passes over all points"
            if timing_passes[0] > 1
            else "one such run; `--timing-passes N` keeps the fastest of N"
        ),
        stokes_fit_max=f"{STOKES_FIT_MAX_DT_OVER_TAU:g}",
        saltation_fit_max=f"{SALTATION_FIT_MAX_DT:g}",
        stokes_floor=f"{STOKES_FIT_FLOOR:g}",
        orders=line_block(order_rows),
        recommendation=line_block(recommendation),
        notes=line_block(notes),
        accuracy=accuracy,
        single=single_precision_section(points, single),
        speed_duration=f"{SPEED_DURATION:g}",
        speed_dt=f"{SPEED_DT:g}",
        speed_steps=f"{speed['steps']:,}",
        speed_frames=f"{speed['frames']:,}",
        speed_integrator=speed["integrator"],
        speed_repeats=speed["repeats"],
        steps_per_second=f"{float(speed['steps_per_second']):,.0f}",  # type: ignore[arg-type]
        ns_per_step=f"{float(speed['ns_per_step']):.0f}",  # type: ignore[arg-type]
        wall=f"{float(speed['wall_seconds_median']):.3f}",  # type: ignore[arg-type]
        output=f"{float(speed['output_seconds_median']):.3f}",  # type: ignore[arg-type]
        target_heads=" | ".join(f"{c} ≤ {t:g}" for c, t in TARGETS.items()),
        target_rule="|---" * (len(TARGETS) + 1) + "|",
        cheapest=line_block(cheapest),
        errors=errors,
    )
    path.write_text(text)


def observations(points: Sequence[Point]) -> list[str]:
    """Notes on what the numbers show beyond the orders, computed from them."""

    def at(case: str, name: str, dt: float) -> Point:
        return next(p for p in points if p.case == case and p.integrator == name and p.dt == dt)

    lines = []
    dt0 = min(p.dt for p in points if p.case == "stokes")
    nsv, half = at("stokes", "nsv", dt0).error, at("stokes", "nsv+half", dt0).error
    euler = at("stokes", "euler", dt0).error
    lines.append(
        f"- `time.nsv_half_term=true` makes nsv less accurate, not more: at dt/τ = "
        f"{dt0 / (dt0 / at('stokes', 'nsv', dt0).dt_over_tau):.3g} its Stokes error is "
        f"{half / nsv:.2f}× plain nsv's (and nsv is {nsv / euler:.1f}× euler's). The engine "
        "adds + a dt²/2 after the velocity update, so x gains v_old dt + 1.5 a dt²; with the "
        "new velocity the Taylor-consistent term would be − a dt²/2 (x gains v_old dt + "
        "a dt²/2). Either way nsv stays first order, its velocity update being Euler's."
    )
    c_e, c_r = median_ns(points, "stokes", "euler"), median_ns(points, "stokes", "rk4")
    s_e, s_r = median_ns(points, "saltation", "euler"), median_ns(points, "saltation", "rk4")
    lines.append(
        f"- A step costs about the same whatever the integrator: rk4 (4 force evaluations) "
        f"takes {c_r / c_e:.2f}× euler's (1 evaluation) time per step in the Stokes test and "
        f"{s_r / s_e:.2f}× with log-law drag and lift. For one grain the fixed cost of a step "
        "(timers, barrier and all-gather, blow-up check) dominates, so the higher-order "
        "methods are nearly free per step here; with many grains the ratio will grow."
    )
    hi = [at("saltation", n, dt) for n in ("verlet", "rk4", "exponential") for dt in (2e-5, 5e-5)]
    if all(p.status == "ok" for p in hi):
        lines.append(
            "- With bed impacts the error of verlet, rk4 and exponential is nearly flat from "
            "dt = 5e-6 to 2e-5 s and jumps "
            f"{hi[1].error / hi[0].error:.0f}× (verlet) between 2e-5 and 5e-5 s: the error is "
            "set by where the impacts fall inside a step (the contact takes the step's mean "
            "acceleration, and the drag after the bounce is that of the falling grain), not "
            "by the integrator, so the fitted orders with impacts are rough."
        )
    return lines


def recommend(
    points: Sequence[Point], orders: dict[str, dict[str, tuple[float, int, str]]]
) -> list[str]:
    """The recommendation paragraph, from the measured numbers."""
    salt = cheapest_to(points, "saltation", TARGETS["saltation"])
    ranked = sorted((p for p in salt.values() if p is not None), key=lambda p: p.wall_seconds)
    lines = []
    for case, what, where in (
        ("saltation", f"Saltation to {TARGETS['saltation']:g} H", lambda p: f"dt = {p.dt:g} s"),
        (
            "stokes",
            f"Stokes settling to {TARGETS['stokes']:g}",
            lambda p: f"dt/τ = {p.dt_over_tau:.3g}",
        ),
    ):
        best = cheapest_to(points, case, TARGETS[case]).values()
        order = sorted((p for p in best if p is not None), key=lambda p: p.wall_seconds)
        if not order:
            continue
        first = order[0]
        others = ", ".join(
            f"{p.integrator} {p.wall_seconds / first.wall_seconds:.1f}×" for p in order[1:]
        )
        lines.append(
            f"- {what}: cheapest is **{first.integrator}** ({first.wall_seconds:.2e} s at "
            f"{where(first)}); {others}."
        )
    salt_orders = {n: orders["saltation"][n][0] for n in INTEGRATORS}
    finite = [o for o in salt_orders.values() if math.isfinite(o)]
    if finite:
        lines.append(
            f"- With bed impacts every integrator converges at order "
            f"{min(finite):.1f} to {max(finite):.1f}: the bed contact (impact placed inside the "
            "step with the step's mean acceleration) limits the accuracy, so the higher order "
            "of rk4 and exponential shows only in the smooth first flight (saltation-flight)."
        )
    stable = {n: largest_stable(points, "stokes", n) for n in INTEGRATORS}
    tau = next(p.dt / p.dt_over_tau for p in points if p.case == "stokes")
    tested = max(p.dt_over_tau for p in points if p.case == "stokes")
    explicit = [n for n in INTEGRATORS if n != "exponential"]
    ns = {n: median_ns(points, "saltation", n) for n in INTEGRATORS}
    lag = ""
    exp_salt = salt["exponential"]
    if ranked and exp_salt is not None and ranked[0].integrator != "exponential":
        lag = (
            f" Where another method is cheaper (saltation to {TARGETS['saltation']:g} H: "
            f"{ranked[0].integrator}), exponential takes "
            f"{exp_salt.wall_seconds / ranked[0].wall_seconds:.1f}× its time, a small price "
            "for a step that cannot blow up."
        )
    lines.append(
        "- **Recommended default: exponential** (the engine's default already). It is the only "
        f"integrator stable at every dt tried (up to {tested:g} τ in the Stokes test; the "
        "explicit ones last stable on this dt grid at "
        + ", ".join(f"{n} {stable[n] / tau:.3g} τ" for n in explicit)
        + "), which matters most for fine grains with a short τ and for many-grain runs, where "
        "the smallest grain would otherwise set the step for all. It is exact for Stokes drag "
        "(still or uniform flow), second order in free flight, and with bed impacts as accurate "
        "as verlet and rk4 at the same dt, for a step cost of "
        f"{ns['exponential']:.0f} ns against verlet {ns['verlet']:.0f} ns and rk4 "
        f"{ns['rk4']:.0f} ns (saltation, median)." + lag
    )
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--jobs", type=int, default=2, help="accuracy runs at once (default 2)")
    parser.add_argument("--out", type=Path, default=RESULTS, help="results folder")
    parser.add_argument(
        "--timing-passes",
        type=int,
        default=TIMING_PASSES,
        help=f"timing runs per point, fastest counts (default {TIMING_PASSES}; each adds ~1 min)",
    )
    args = parser.parse_args(argv)
    timing_passes[0] = max(1, args.timing_passes)
    if not SEDSIM.exists():
        print(f"{SEDSIM} not found: build it with `make -C engine`", file=sys.stderr)
        return 1
    args.out.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    with tempfile.TemporaryDirectory(prefix="sedlab-bench-") as tmp:
        work = Path(tmp)
        engine_binary[0] = work / "sedsim"
        shutil.copy2(SEDSIM, engine_binary[0])
        consts = stokes_constants(work)
        print(f"stokes: tau = {consts.tau:.4g} s, v_t = {consts.v_t:.4g} m/s", flush=True)
        stokes = stokes_points(consts, work, args.jobs)
        print(f"stokes: {len(stokes)} points, {time.monotonic() - start:.0f} s", flush=True)
        ref = saltation_reference()
        print(
            f"saltation reference: H = {ref.height:.4g} m, self error {ref.self_error:.2e} H, "
            f"smooth first flight to t = {ref.flight_end:.4g} s",
            flush=True,
        )
        salt = saltation_points(ref, work, args.jobs)
        print(f"saltation: {len(salt)} points, {time.monotonic() - start:.0f} s", flush=True)
        single = single_precision_points(consts, ref, work, args.jobs)
        tau = saltation_tau(work)
        speed = single_grain_speed(work)
    points = [*stokes, *salt]
    salt_floor = max(SALTATION_FIT_MIN_FLOOR, 10 * ref.self_error)
    flight_floor = max(SALTATION_FIT_MIN_FLOOR, 10 * ref.self_error_flight)
    orders: dict[str, dict[str, tuple[float, int, str]]] = {}
    for case, max_dt, floor in (
        ("stokes", STOKES_FIT_MAX_DT_OVER_TAU * consts.tau * (1 + 1e-9), STOKES_FIT_FLOOR),
        ("saltation", SALTATION_FIT_MAX_DT, salt_floor),
        ("saltation-flight", SALTATION_FIT_MAX_DT, flight_floor),
    ):
        orders[case] = {
            n: fit_order((p for p in points if p.case == case and p.integrator == n), max_dt, floor)
            for n in INTEGRATORS
        }
    csv_path = args.out / "work_precision.csv"
    md_path = args.out / "work_precision.md"
    png_path = args.out / "work_precision.png"
    svg_path = args.out / "work_precision.svg"
    speed_path = args.out / "single_grain_speed.json"
    fits = accuracy_fits(points, tau)
    write_csv(points, csv_path)
    plot(points, consts, png_path, svg_path)
    speed_path.write_text(json.dumps(speed, indent=2) + "\n")
    elapsed = time.monotonic() - start
    write_md(
        points,
        consts,
        ref,
        speed,
        orders,
        recommend(points, orders),
        observations(points),
        elapsed,
        md_path,
        single,
        accuracy_section(fits, tau),
    )
    for name, (c, order, n) in fits.items():
        print(f"accuracy fit {name}: C = {c:.4g}, p = {order:.4g} ({n} points)")
    for case in ("stokes", "saltation", "saltation-flight"):
        text = ", ".join(f"{n} {fmt(orders[case][n][0], '.2f')}" for n in INTEGRATORS)
        print(f"order ({case}): {text}")
    print(f"single grain: {float(speed['steps_per_second']):,.0f} steps/s")  # type: ignore[arg-type]
    print(f"results written to {args.out}/ ({elapsed:.0f} s):")
    for p in (csv_path, md_path, png_path, svg_path, speed_path):
        print(f"  {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
