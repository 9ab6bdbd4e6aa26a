"""The bench reports come from bench/templates/ through bench/common.py's render: every template
is filled (no `$field` left), and a report rendered from a committed result's data is the
committed report, byte for byte, where the data holds all the report says."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from .conftest import ROOT, load_bench

RESULTS = ROOT / "bench" / "results"
TEMPLATES = ROOT / "bench" / "templates"
LEFT = re.compile(r"\$(\w+|\{\w+\})")
common = load_bench("common")


def filled(text: str) -> str:
    assert not LEFT.findall(text), LEFT.findall(text)
    return text


def output_speed() -> str:
    committed = (RESULTS / "output_speed.md").read_text()
    m = re.search(r"on this machine \((\d+) cores, (\S+)\), load average ([\d.]+)", committed)
    assert m, "output_speed.md names its machine"
    rows = json.loads((RESULTS / "output_speed.json").read_text())
    text = load_bench("output_speed").markdown(rows, int(m[1]), m[2], float(m[3]))
    assert text == committed
    return text


def pile() -> str:
    text = load_bench("pile").markdown(json.loads((RESULTS / "pile.json").read_text()))
    assert text == (RESULTS / "pile.md").read_text()
    return text


def presets() -> str:
    rows = [f"| ex{n} | 1 | 1000 | 1 | 0.50 | 10 | yes |" for n in range(3)]
    text = load_bench("presets").markdown(rows, "a test machine")
    assert text.endswith("\n".join(rows) + "\n") and "on a test machine." in text
    return text


def saltation() -> str:
    """From the committed table (saltation.csv) and made-up sensitivity runs: the table's lines
    are the committed report's."""
    salt = load_bench("saltation")
    with open(RESULTS / "saltation.csv", newline="") as f:
        read = list(csv.DictReader(f))
    tables = [
        [
            {k: float(v) if "." in v else int(v) for k, v in r.items() if k != "forces"}
            for r in read
            if r["forces"] == name
        ]
        for name in salt.RUNS
    ]
    scene = {
        "forces": {"lift_coefficient": 0.2, "added_mass_coefficient": 0.5, "magnus_coefficient": 1},
        "bed": {"restitution": 0.65, "friction": 0.3, "rolling_friction": 0.05, "size_spread": 0.2},
        "fluid": {"roughness": 0.00125},
        "time": {"dt": 2e-5},
    }
    sensitivity = [
        (name, salt.Hops(2.0, 0.03, 10.0, 100 + n, 1.0, 9.0, 6.0, 0.9, 0.4, 3))
        for n, (name, _) in enumerate(salt.SENSITIVITY)
    ]
    made_up = (0.03, 10.0, 100, 1.0, 9.0, 6.0, 0.9, 0.4, 3, 100.0, 20.0)
    full = [salt.Hops(t, *made_up) for t in salt.STAGES]
    text = salt.markdown(*tables, scene, sensitivity, full)
    committed = (RESULTS / "saltation.md").read_text().splitlines()
    table = [line for line in text.splitlines() if line.startswith("| T*") or "| 1.0 |" in line]
    assert table and all(line in committed for line in table)
    return text


def scaling(tmp_path: Path, kernels: bool = True, failed: bool = True) -> str:
    """From the committed scaling.csv, with made-up active-collision rows and kernel costs (or
    none) and two rows without numbers (or none): the results table is the committed one's."""
    sc = load_bench("scaling")
    with open(RESULTS / "scaling.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    results = [
        sc.Result(
            r["code"],
            r["mode"],
            r["search"],
            int(r["ranks"]),
            int(r["N"]),
            int(r["steps"]),
            *(
                None if r[k] == "" else float(r[k])
                for k in (
                    "wall_seconds",
                    "compute_seconds",
                    "communication_seconds",
                    "setup_seconds",
                )
            ),
            None if r["list_rebuilds"] == "" else int(r["list_rebuilds"]),
            int(r["repeats"]),
            r["status"],
        )
        for r in rows
    ]
    if failed:
        results += [
            sc.Result("sedsim", "domain", "cells", 2, 10, 200, status="failed: exit 3"),
            sc.Result("lammps", "lammps", "neighbor-bin", 1, 10, 200, status="no lmp"),
        ]
    active = [
        sc.ActiveResult("sedsim", 1, 100_000, [4.0], 1.2e4, 20, "avx2"),
        sc.ActiveResult("sedsim", 2, 100_000, [2.5], 1.2e4, 9, "avx2"),
        sc.ActiveResult("lammps", 1, 100_000, [30.0], 1.3e4, None, ""),
    ]
    costs = {key: 1.5 + n for n, (key, _) in enumerate(sc.KERNEL_ROWS)}
    costs.update(grains_in_cache=4096, force_law="schiller-naumann", integrator="nsv")
    path = tmp_path / "scaling.md"
    sizes = sorted({r.n for r in results})
    sc.write_md(results, sizes, path, False, 100.0, costs if kernels else None, active)
    text = path.read_text()
    committed = (RESULTS / "scaling.md").read_text().splitlines()
    table = [line for line in text.splitlines() if line.startswith(("| sedsim |", "| lammps"))]
    assert table and all(line in committed for line in table[: len(rows)])
    assert ("## Rows without numbers" in text) == failed
    assert ("## Active collisions" in text) and ("## Where the time goes" in text)
    assert ("bench_kernels did not run" in text) != kernels
    return text


def work_precision(tmp_path: Path, sections: bool = True) -> str:
    """From the committed work_precision.csv and single_grain_speed.json, made-up constants and
    orders, with or without the accuracy and single-precision sections: the saltation error
    tables are the committed report's."""
    wp = load_bench("work_precision")

    def num(v: str) -> float:
        return float(v) if v else math.nan

    with open(RESULTS / "work_precision.csv", newline="") as f:
        points = [
            wp.Point(
                r["case"],
                r["integrator"],
                num(r["dt"]),
                num(r["dt_over_tau"]),
                0,
                num(r["error"]),
                num(r["wall_seconds"]),
                num(r["ns_per_step"]),
                r["status"],
            )
            for r in csv.DictReader(f)
        ]
    speed = json.loads((RESULTS / "single_grain_speed.json").read_text())
    speed.setdefault("sedsim_version", "test")
    consts = wp.StokesConstants(1e-4, 2650.0, 998.2, 1.002e-3, 9.81)
    ref = wp.Reference(np.zeros(2), np.zeros((2, 3)), 2.3e-3, 0.046, 1.2e-6, 3.4e-8)
    orders = {
        case: {name: (1.0 + k / 3, 5, "") for k, name in enumerate(wp.INTEGRATORS)}
        for case in ("stokes", "saltation", "saltation-flight")
    }
    single = [
        dataclasses.replace(p, error=p.error * 1.1)
        for p in points
        if p.integrator == wp.SINGLE_INTEGRATOR
    ]
    accuracy = wp.accuracy_section(wp.accuracy_fits(points, 0.01), 0.01)
    path = tmp_path / "work_precision.md"
    wp.write_md(
        points,
        consts,
        ref,
        speed,
        orders,
        wp.recommend(points, orders),
        wp.observations(points),
        100.0,
        path,
        single if sections else (),
        accuracy if sections else "",
    )
    text = path.read_text()
    committed = (RESULTS / "work_precision.md").read_text().splitlines()
    tables = text[text.index("### Saltation, whole run: error") :].splitlines()
    assert len(tables) > 10 and all(line in committed for line in tables)
    assert ("## Accuracy hint" in text) == sections
    assert ("## Single-precision forces" in text) == sections
    return text


REPORTS = {
    "output_speed": output_speed,
    "pile": pile,
    "presets": presets,
    "saltation": saltation,
}
# scaling.md and work_precision.md are put together from five templates each: scaling's first
# case fills all but scaling_no_kernels, its second that one; work_precision's first fills all
WORK_PRECISION = [
    "work_precision",
    "work_precision_accuracy",
    "work_precision_errors",
    "work_precision_floors",
    "work_precision_single",
]
SCALING = ["scaling", "scaling_active", "scaling_kernels", "scaling_missing", "scaling_no_kernels"]
SCALING_CASES = {"every-section": {}, "no-kernels-no-failures": {"kernels": False, "failed": False}}


def test_every_template_has_a_report_here() -> None:
    assert {p.stem for p in TEMPLATES.glob("*.md")} == set(REPORTS) | set(SCALING) | set(
        WORK_PRECISION
    )


@pytest.mark.parametrize("name", sorted(REPORTS))
def test_the_report_is_filled_from_its_template(name: str) -> None:
    filled(REPORTS[name]())


@pytest.mark.parametrize("case", sorted(SCALING_CASES))
def test_scaling_is_filled_from_its_templates(case: str, tmp_path: Path) -> None:
    filled(scaling(tmp_path, **SCALING_CASES[case]))


@pytest.mark.parametrize("sections", [True, False], ids=["every-section", "no-optional-sections"])
def test_work_precision_is_filled_from_its_templates(sections: bool, tmp_path: Path) -> None:
    filled(work_precision(tmp_path, sections))


def test_render_refuses_a_missing_or_unused_field(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(common, "TEMPLATES", tmp_path)
    (tmp_path / "t.md").write_text("a $x and ${y}z, $$5\n")
    assert common.render("t", x=1, y="Y") == "a 1 and Yz, $5\n"
    with pytest.raises(KeyError, match=r"no value for \['y'\]"):
        common.render("t", x=1)
    with pytest.raises(KeyError, match=r"no place for \['w'\]"):
        common.render("t", x=1, y=2, w=3)


@pytest.mark.parametrize("generic_ns, verdict", [(15.0, "holds"), (17.0, "does not hold")])
def test_scaling_holds_each_kernel_variant_to_its_own_bound(generic_ns: float, verdict: str):
    """The full scene's bound follows the kernels' instruction set (issue 18: 8 ns with AVX2 and
    AVX-512, 16 ns with x86-64-v2), and each variant's rows are named by it."""
    sc = load_bench("scaling")
    machine = load_bench("machine")
    kernels = machine.EngineKernels(
        built="generic, x86-64-v3, x86-64-v4",
        runs_here=["generic", "x86-64-v3", "x86-64-v4"],
        chosen="x86-64-v4",
        generic_target="x86-64-v2",
    )
    results = [
        sc.Result("sedsim", mode, "cells", 1, n, 200, wall_seconds=ns * n * 200 * 1e-9)
        for n in (100_000, 1_000_000)
        for mode, ns in (
            ("domain", 7.5),
            (sc.VARIANT_MODE + "x86-64-v3", 8.5),
            (sc.VARIANT_MODE + "generic", generic_ns),
        )
    ]
    rows = {t: (m, v) for t, m, v in sc.targets(results, [100_000, 1_000_000], kernels)}
    name = "full scene <= {} ns/particle-step/core, 1 rank, {}"
    assert rows[name.format(8, "domain (x86-64-v4 kernels)")][1] == "holds"
    assert rows[name.format(8, "domain, x86-64-v3 kernels")][1] == "does not hold"
    generic = rows[name.format(16, "domain, generic kernels (built for x86-64-v2)")]
    assert generic == (f"N=1e+05: {generic_ns:.3g} ns, N=1e+06: {generic_ns:.3g} ns", verdict)
