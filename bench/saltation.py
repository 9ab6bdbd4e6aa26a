"""Saltation of the lesson's grain against published statistics.

The engine's default single grain (0.5 mm quartz in water at 20 C over the random rough bed),
with the two forces the lesson leaves for later switched on (added mass and the Magnus force:
SALTATION_FORCES), is run at transport stages T* = (u*^2 - u*c^2) / u*c^2 of 1, 2 and 5, with u*c
from the Shields curve of Soulsby and Whitehouse (1997) (physics.md); and again with the lesson's
forces alone (the engine's defaults). Its trajectory is cut into hops, and their mean height and
length and the grain's mean streamwise speed are compared with:

* Wiberg and Rubin 1989 (J. Geophys. Res. 94(C4), 5011-5016), the fit to their saltation model
  and data: delta_b / D = 0.68 S / (1 + a2 S), a2 = 0.0204 (ln D_cm)^2 + 0.0220 ln D_cm + 0.0709,
  where their transport stage S is the ratio tau_b / tau_c = 1 + T* (the literature check in
  saltation.md: every implementation of the fit found reads it so);
* van Rijn 1984 (J. Hydraul. Eng. 110(10), 1431-1456), as physics.md quotes it:
  delta_b / D = 0.3 D*^0.7 T^0.5 and lambda_b / D = 3 D*^0.6 T^0.9;
* for the speed, the range Julien and Bounvilay (2013, J. Hydraul. Eng., "Velocity of rolling
  bed load particles") measured for grains moving continuously over fixed rough beds:
  2.5 < V_p / u* < 12.5.

How a hop is counted: the trajectory is cut at the bed impacts (a frame falling, the next rising,
the grain's bottom below the bed's crest plus one diameter); a hop's height is the highest
position of the grain's centre in it less the centre's height at take-off, its length the
streamwise distance from take-off to landing; hops lower than 0.1 D are not counted (they are
the grain's rolling and bouncing among the bed grains). The table also gives the apex of the
grain's bottom above the bed's crest, the other common reference.

The comparison is with published numbers only: this script shares no code with the engine (it
runs the binary and reads its HDF5). Writes bench/results/saltation.{md,csv,svg,png}.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import MPI_ROOT_ENV, RESULTS, ROOT, SEDSIM, render  # noqa: E402
from reference_saltation import SaltationScene  # noqa: E402

# 0.5 mm quartz in water at 20 C (physics.md), as the engine's default scene
D = 5e-4
RHO_S, RHO_F, MU, G = 2650.0, 998.2, 1.002e-3, 9.81
STAGES = (1.0, 2.0, 5.0)
MIN_HOP = 0.1  # of D: lower hops are not counted

# the forces of a grain in water that the lesson leaves for a later one (engine defaults off):
# the added mass of the water it carries along, and the spin lift of the spin the bed's
# friction gives it (the Magnus force, on each grain's own spin)
SALTATION_FORCES = ("forces.added_mass=true", "forces.magnus=true")

# the turbulent fluctuations of the flow (engine/src/turbulence.h), off by default
TURBULENT = ("fluid.turbulence=true",)

# the report's three tables: the validated model, the same in the turbulent flow, the lesson's
# forces alone (the engine's defaults); saltation.csv's `forces` column names them
RUNS = {
    "added mass + Magnus": SALTATION_FORCES,
    "added mass + Magnus, turbulence": (*SALTATION_FORCES, *TURBULENT),
    "lesson's forces": (),
}

# the Magnus force at half Rubinow and Keller's, whose coefficient is derived for Reynolds
# numbers far below the grain's (saltation.md)
HALF_MAGNUS = "forces.magnus_coefficient=0.5"

# how the forces and constants move the hops: one change at a time from SALTATION_FORCES, at T* = 2
SENSITIVITY = (
    ("added mass and Magnus force (the rows above)", ()),
    ("forces.added_mass=false", ("forces.added_mass=false",)),
    ("forces.magnus=false", ("forces.magnus=false",)),
    (
        "the lesson's forces (forces.added_mass=false, forces.magnus=false)",
        ("forces.added_mass=false", "forces.magnus=false"),
    ),
    (HALF_MAGNUS, (HALF_MAGNUS,)),
    ("forces.spin_decay=false", ("forces.spin_decay=false",)),
    ("bed.restitution=0.5", ("bed.restitution=0.5",)),
    ("bed.restitution=0.8", ("bed.restitution=0.8",)),
    ("bed.friction=0", ("bed.friction=0",)),
    ("bed.friction=0.5", ("bed.friction=0.5",)),
    ("bed.rolling_friction=0", ("bed.rolling_friction=0",)),
    ("bed.size_spread=0", ("bed.size_spread=0",)),
    ("bed.kind=lattice", ("bed.kind=lattice",)),
    ("forces.lift_coefficient=0.1", ("forces.lift_coefficient=0.1",)),
    ("forces.lift_coefficient=0.4", ("forces.lift_coefficient=0.4",)),
    ("fluid.turbulence=true", TURBULENT),
    (
        "fluid.turbulence=true, fluid.turbulence_time=0.005",
        (*TURBULENT, "fluid.turbulence_time=0.005"),
    ),
    (
        "fluid.turbulence=true, fluid.turbulence_time=0.05",
        (*TURBULENT, "fluid.turbulence_time=0.05"),
    ),
)
SENSITIVITY_STAGE = 2.0

MPI_ENV = MPI_ROOT_ENV


def d_star() -> float:
    s = RHO_S / RHO_F
    nu = MU / RHO_F
    return D * ((s - 1) * G / nu**2) ** (1 / 3)


def critical_shear_velocity() -> float:
    """u*c from the Shields curve of Soulsby and Whitehouse (1997), m/s."""
    ds = d_star()
    theta = 0.30 / (1 + 1.2 * ds) + 0.055 * (1 - math.exp(-0.020 * ds))
    return math.sqrt(theta * (RHO_S / RHO_F - 1) * G * D)


def shear_velocity(stage: float) -> float:
    return critical_shear_velocity() * math.sqrt(1.0 + stage)


def wiberg_rubin_height(stage: float) -> float:
    """Hop height over D, Wiberg and Rubin (1989), at the excess stage T* = tau/tau_c - 1: their
    fit's own stage is the ratio tau_b / tau_c."""
    ln_d = math.log(D * 100.0)
    a2 = 0.0204 * ln_d**2 + 0.0220 * ln_d + 0.0709
    ratio = 1.0 + stage
    return 0.68 * ratio / (1 + a2 * ratio)


def van_rijn_height(stage: float) -> float:
    return 0.3 * d_star() ** 0.7 * stage**0.5


def van_rijn_length(stage: float) -> float:
    return 3.0 * d_star() ** 0.6 * stage**0.9


@dataclass
class Hops:
    stage: float
    shear_velocity: float
    duration: float
    hops: int
    height: float  # mean, of D
    length: float  # mean, of D
    speed: float  # mean streamwise grain speed over the run, of u*
    flying: float  # fraction of the time in counted hops
    above_crest: float  # mean apex of the grain's bottom above the bed's crest, of D
    late_hops: int  # hops that start in the last tenth of the run
    spin: float = 0.0  # median spin about y (rad/s; 0 where the grain does not turn)
    reynolds: float = 0.0  # median Reynolds number of the grain's slip past the log-law flow


def hops_of(time: np.ndarray, pos: np.ndarray, vel: np.ndarray, crest: float) -> list[tuple]:
    """(take-off index, landing index, height, length, apex of the bottom above the crest) of
    each counted hop; heights and lengths in D."""
    z, vz = pos[:, 2], vel[:, 2]
    near = z - 0.5 * D < crest + D
    impacts = np.flatnonzero((vz[:-1] < 0) & (vz[1:] >= 0) & near[1:]) + 1
    out = []
    for a, b in zip(impacts[:-1], impacts[1:], strict=True):
        apex = z[a:b].max()
        height = (apex - z[a]) / D
        if height >= MIN_HOP:
            out.append((a, b, height, (pos[b, 0] - pos[a, 0]) / D, (apex - 0.5 * D - crest) / D))
    return out


def measure(stage: float, duration: float, outdir: Path, *extra: str) -> Hops:
    """Runs the default grain at transport stage `stage` and cuts its path into hops."""
    ustar = shear_velocity(stage)
    cmd = [
        str(SEDSIM),
        f"fluid.shear_velocity={ustar:.6g}",
        f"time.duration={duration}",
        "output.interval=5e-4",
        "output.progress=0",
        *extra,
        "-o",
        str(outdir),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, **MPI_ENV})
    if proc.returncode != 0:
        raise RuntimeError(f"sedsim failed: {proc.stderr}")
    with h5py.File(outdir / "particles.h5", "r") as f:
        time = f["frames/time"][:]
        pos = f["frames/position"][:, 0, :]
        vel = f["frames/velocity"][:, 0, :]
        spins = f["frames/angular_velocity"][:, 0, 1] if "angular_velocity" in f["frames"] else None
        scene = json.loads(f.attrs["scene"])
    bed = scene["bed"]
    spread = float(bed["size_spread"]) if bed["kind"] == "rough" else 0.0
    crest = float(bed["grain_diameter"] or D) * (1 + spread)
    hops = hops_of(time, pos, vel, crest)
    settle = time.searchsorted(0.1 * duration)  # leave the start-up out of the speed
    speed = (pos[-1, 0] - pos[settle, 0]) / (time[-1] - time[settle]) / ustar
    flying = sum(time[h[1]] - time[h[0]] for h in hops) / (time[-1] - time[0])
    late = time.searchsorted(0.9 * duration)
    fluid = scene["fluid"]
    log_law = SaltationScene(
        shear_velocity=ustar, roughness=fluid["roughness"], depth=fluid["depth"]
    )
    flow = np.vectorize(log_law.flow)(pos[:, 2])
    slip = np.hypot(flow - vel[:, 0], np.hypot(vel[:, 1], vel[:, 2]))
    return Hops(
        stage,
        ustar,
        duration,
        len(hops),
        float(np.mean([h[2] for h in hops])) if hops else 0.0,
        float(np.mean([h[3] for h in hops])) if hops else 0.0,
        float(speed),
        float(flying),
        float(np.mean([h[4] for h in hops])) if hops else 0.0,
        sum(1 for h in hops if h[0] >= late),
        float(np.median(spins)) if spins is not None else 0.0,
        float(np.median(slip) * D * fluid["density"] / fluid["viscosity"]),
    )


def table(results: list[Hops]) -> list[dict]:
    rows = []
    for r in results:
        wr, vh = wiberg_rubin_height(r.stage), van_rijn_height(r.stage)
        vl = van_rijn_length(r.stage)
        rows.append(
            {
                "T*": r.stage,
                "u* (m/s)": round(r.shear_velocity, 5),
                "simulated s": r.duration,
                "hops": r.hops,
                "hops in last tenth": r.late_hops,
                "height/D": round(r.height, 3),
                "W&R height/D": round(wr, 3),
                "height / W&R": round(r.height / wr, 3),
                "vR height/D": round(vh, 3),
                "height / vR": round(r.height / vh, 3),
                "length/D": round(r.length, 2),
                "vR length/D": round(vl, 2),
                "length / vR": round(r.length / vl, 3),
                "apex above crest/D": round(r.above_crest, 3),
                "speed/u*": round(r.speed, 2),
                "time in hops": round(r.flying, 3),
            }
        )
    return rows


def figure(rows: list[dict], turbulent: list[dict], lesson: list[dict], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stages = np.linspace(0.5, 6, 100)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    panels = (
        ("height/D", "mean hop height / D (-)", "Hop height, 0.5 mm quartz in water",
         (("Wiberg & Rubin 1989 fit", "-", wiberg_rubin_height),
          ("van Rijn 1984", "--", van_rijn_height))),
        ("length/D", "mean hop length / D (-)", "Hop length",
         (("van Rijn 1984", "--", van_rijn_length),)),
    )  # fmt: skip
    points = (
        (rows, "o", "full", "sedsim, added mass + Magnus"),
        (turbulent, "s", "none", "the same, fluid.turbulence=true"),
        (lesson, "^", "none", "sedsim, the lesson's forces"),
    )
    for ax, (column, ylabel, title, curves) in zip(axes, panels, strict=True):
        for label, style, relation in curves:
            ax.plot(stages, [relation(t) for t in stages], style, label=label)
        for data, marker, fill, label in points:
            ax.plot(
                [r["T*"] for r in data], [r[column] for r in data], marker, fillstyle=fill,
                label=label,
            )  # fmt: skip
        ax.set_xlabel("transport stage T* (-)")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.legend(fontsize=8)
    fig.tight_layout()
    for ext in ("svg", "png"):
        fig.savefig(out / f"saltation.{ext}", dpi=110)
    plt.close(fig)


def feasible(stage: float) -> str:
    """Whether one mean hop height meets both targets (1.5 of W&R, 2 of van Rijn) at a stage."""
    low = max(van_rijn_height(stage) / 2, wiberg_rubin_height(stage) / 1.5)
    high = min(2 * van_rijn_height(stage), 1.5 * wiberg_rubin_height(stage))
    if low < high:
        return (
            f"both targets can hold at once at T* = {stage:g}, for a mean height between "
            f"{low:.3f} D and {high:.3f} D."
        )
    return (
        f"no single mean height meets both targets at T* = {stage:g} (it would need one above "
        f"{low:.3f} D and below {high:.3f} D)."
    )


def verdict(ratios: list[float], factor: float) -> str:
    """'within' when every ratio lies within the factor, else 'not within'."""
    return "within" if all(1 / factor <= r <= factor for r in ratios) else "not within"


def markdown_table(rows: list[dict]) -> str:
    cols = list(rows[0])
    return "\n".join(
        [
            "| " + " | ".join(cols) + " |",
            "|" + "---|" * len(cols),
            *("| " + " | ".join(str(r[c]) for c in cols) + " |" for r in rows),
        ]
    )


def span(values: list[float], digits: int = 2) -> str:
    """'low to high', or the one value where both print alike."""
    low, high = f"{min(values):.{digits}f}", f"{max(values):.{digits}f}"
    return low if low == high else f"{low} to {high}"


def spread(rows: list[dict], column: str) -> str:
    return span([r[column] for r in rows])


def markdown(
    rows: list[dict],
    turbulent: list[dict],
    lesson: list[dict],
    scene: dict,
    sensitivity: list[tuple[str, Hops]],
    full: list[Hops],
) -> str:
    """The report; full: the runs of the first table (rows), for their spins and slips."""
    wr = [r["height / W&R"] for r in rows]
    vh = [r["height / vR"] for r in rows]
    vl = [r["length / vR"] for r in rows]
    sp = [r["speed/u*"] for r in rows]
    apart = [van_rijn_height(t) / wiberg_rubin_height(t) for t in STAGES]
    wr2 = wiberg_rubin_height(SENSITIVITY_STAGE)
    vh2, vl2 = van_rijn_height(SENSITIVITY_STAGE), van_rijn_length(SENSITIVITY_STAGE)
    changes = [
        f"| {name} | {h.hops} | {h.height:.3f} | {h.height / wr2:.3f} | {h.height / vh2:.3f} | "
        f"{h.length:.2f} | {h.length / vl2:.3f} | {h.speed:.2f} |"
        for name, h in sensitivity
    ]
    first, last = rows[0], rows[-1]
    steadiness = [t["height/D"] / r["height/D"] for t, r in zip(turbulent, rows, strict=True)]
    raised_h = [r["height/D"] / q["height/D"] for r, q in zip(rows, lesson, strict=True)]
    raised_l = [r["length/D"] / q["length/D"] for r, q in zip(rows, lesson, strict=True)]
    changed = dict(sensitivity)
    return render(
        "saltation",
        d_star=f"{d_star():.2f}",
        u_star_c=f"{critical_shear_velocity():.5f}",
        lift=scene["forces"]["lift_coefficient"],
        added_mass=scene["forces"]["added_mass_coefficient"],
        magnus=scene["forces"]["magnus_coefficient"],
        restitution=scene["bed"]["restitution"],
        bed_friction=scene["bed"]["friction"],
        rolling=scene["bed"]["rolling_friction"],
        spread=f"{scene['bed']['size_spread']:.0%}",
        roughness=scene["fluid"]["roughness"],
        dt=scene["time"]["dt"],
        table=markdown_table(rows),
        turbulent_table=markdown_table(turbulent),
        lesson_table=markdown_table(lesson),
        late_hops=min(r["hops in last tenth"] for r in rows),
        flying=f"{min(r['time in hops'] for r in rows):.0%}",
        wr_range=spread(rows, "height / W&R"),
        wr_verdict=verdict(wr, 1.5),
        vh_range=spread(rows, "height / vR"),
        vl_range=spread(rows, "length / vR"),
        vr_verdict=verdict(vh + vl, 2.0),
        sp_range=span(sp, 1),
        sp_verdict="inside" if 2.5 < min(sp) and max(sp) < 12.5 else "outside",
        apart_min=f"{min(apart):.1f}",
        apart_max=f"{max(apart):.1f}",
        feasible=feasible(1.0),
        ratio_first=f"{first['length/D'] / first['height/D']:.1f}",
        ratio_last=f"{last['length/D'] / last['height/D']:.1f}",
        vr_ratio_first=f"{van_rijn_length(first['T*']) / van_rijn_height(first['T*']):.1f}",
        vr_ratio_last=f"{van_rijn_length(last['T*']) / van_rijn_height(last['T*']):.1f}",
        lesson_wr=spread(lesson, "height / W&R"),
        lesson_vh=spread(lesson, "height / vR"),
        lesson_vl=spread(lesson, "length / vR"),
        raised_h=span(raised_h),
        raised_l=span(raised_l),
        t_wr=spread(turbulent, "height / W&R"),
        t_vh=spread(turbulent, "height / vR"),
        t_vl=spread(turbulent, "length / vR"),
        t_steady=span(steadiness),
        t_hops_min=min(r["hops"] for r in turbulent),
        sensitivity_stage=f"{SENSITIVITY_STAGE:g}",
        sensitivity="\n".join(changes),
        half_magnus_vh=f"{changed[HALF_MAGNUS].height / vh2:.2f}",
        half_magnus_vl=f"{changed[HALF_MAGNUS].length / vl2:.2f}",
        half_magnus_wr=f"{changed[HALF_MAGNUS].height / wr2:.2f}",
        no_magnus_vh=f"{changed['forces.magnus=false'].height / vh2:.2f}",
        no_magnus_vl=f"{changed['forces.magnus=false'].length / vl2:.2f}",
        no_added_vh=f"{changed['forces.added_mass=false'].height / vh2:.2f}",
        no_added_vl=f"{changed['forces.added_mass=false'].length / vl2:.2f}",
        restitution_half=f"{changed['bed.restitution=0.5'].height / wr2:.2f}",
        t_vr_verdict=verdict(
            [r["height / vR"] for r in turbulent] + [r["length / vR"] for r in turbulent], 2.0
        ),
        spin=span([r.spin for r in full], 0),
        reynolds=span([r.reynolds for r in full], 0),
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=30.0, help="simulated seconds per T*")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args()
    subprocess.run(["make", "-C", str(ROOT / "engine"), "build/sedsim"], check=True)
    with tempfile.TemporaryDirectory() as tmp:
        measured = {
            name: [measure(t, args.duration, Path(tmp) / f"{k}-{t:g}", *extra) for t in STAGES]
            for k, (name, extra) in enumerate(RUNS.items())
        }
        with h5py.File(Path(tmp) / f"0-{STAGES[0]:g}" / "particles.h5", "r") as f:
            scene = json.loads(f.attrs["scene"])
        sensitivity = [
            (
                name,
                measure(
                    SENSITIVITY_STAGE,
                    args.duration / 3,
                    Path(tmp) / f"s{k}",
                    *SALTATION_FORCES,
                    *extra,
                ),
            )  # fmt: skip
            for k, (name, extra) in enumerate(SENSITIVITY)
        ]
    rows, turbulent, lesson = (table(m) for m in measured.values())
    args.out.mkdir(parents=True, exist_ok=True)
    with open(args.out / "saltation.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["forces", *rows[0]])
        w.writeheader()
        for name, data in zip(RUNS, (rows, turbulent, lesson), strict=True):
            w.writerows({"forces": name, **r} for r in data)
    report = markdown(rows, turbulent, lesson, scene, sensitivity, next(iter(measured.values())))
    (args.out / "saltation.md").write_text(report)
    figure(rows, turbulent, lesson, args.out)
    print((args.out / "saltation.md").read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
