"""A class of report bundles made from real engine runs, from excellent to poor.

Each profile says what a student did (which parameters, which values, what figures, what text)
and which scores the rubric's wording gives that (the reasoning is in each profile's `why`).
Scenes start from the exercise's own preset (read from exercises/), so nothing is retyped; the
engine runs each distinct scene once (cached by the scene's hash), and the class is built once
per test session however many xdist workers use it (tests/grading/conftest.py).
"""

from __future__ import annotations

import copy
import hashlib
import json
import random
import subprocess
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from grading import build
from grading.bundle import Bundle
from grading.verify import WORKERS
from sedlab.engine import SEDSIM
from sedlab.exercises import get_key, load, set_key

ROOT = Path(__file__).resolve().parents[2]
EXERCISE = "single-grain-study"
# the five parameters of exercise 2 and the values a careful student picks (all sensible)
GOOD = {
    "particles.diameter": [2.5e-4, 5e-4, 1e-3, 2e-3],
    "particles.density": [1400, 2650, 4000, 5000],
    "initial.position": "z",  # z of the start: 1.5, 3, 6, 10 mm (x and y as in the preset)
    "initial.velocity": "vz",  # vertical start speed 0.05 to 0.45 m/s
    "fluid.shear_velocity": [0.02, 0.03, 0.06, 0.1],
}
NAMES = {
    "particles.diameter": "grain diameter",
    "particles.density": "grain density",
    "initial.position": "start position",
    "initial.velocity": "start velocity",
    "fluid.shear_velocity": "shear velocity",
}


def base_scene() -> dict[str, Any]:
    scene = copy.deepcopy(load().get(EXERCISE)["preset"])
    set_key(scene, "time.duration", 0.2)
    set_key(scene, "output.csv", False)
    return scene


def good_values(key: str, n: int = 4) -> list[Any]:
    base = base_scene()
    spec = GOOD[key]
    if spec == "z":
        x, y, _ = get_key(base, "initial.position")
        return [[x, y, z] for z in (1.5e-3, 3e-3, 6e-3, 1e-2)][:n]
    if spec == "vz":
        return [[0.2, 0, vz] for vz in (0.05, 0.15, 0.3, 0.45)][:n]
    return list(spec)[:n]


def engine_digest() -> str:
    """The built engine's hash: what is made from its runs is shared only for the same binary."""
    return hashlib.sha256(SEDSIM.read_bytes()).hexdigest()[:16]


class Engine:
    """Runs scenes with the real engine, each distinct scene once (cache by scene hash)."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.cache: dict[str, Path] = {}

    @staticmethod
    def key(scene: dict[str, Any]) -> str:
        return hashlib.sha256(json.dumps(scene, sort_keys=True).encode()).hexdigest()[:32]

    def _run(self, scene: dict[str, Any]) -> Path:
        key = self.key(scene)
        out = self.folder / key
        if not (out / "particles.h5").exists():
            (self.folder / f"{key}.json").write_text(json.dumps(scene))
            subprocess.run(
                [str(SEDSIM), f"{key}.json", "output.progress=0", "-o", key],
                cwd=self.folder,
                check=True,
                capture_output=True,
                timeout=120,
            )
        return out / "particles.h5"

    def run_all(self, scenes: list[dict[str, Any]]) -> None:
        todo = {self.key(s): s for s in scenes if self.key(s) not in self.cache}
        # a short run mostly waits for MPI to start: more at once than cores
        with ThreadPoolExecutor(max_workers=WORKERS) as pool:
            for key, h5 in zip(todo, pool.map(self._run, todo.values()), strict=True):
                self.cache[key] = h5

    def h5(self, scene: dict[str, Any]) -> Path:
        return self.cache[self.key(scene)]


@dataclass
class Series:
    key: str
    values: list[Any]
    also: dict[str, list[Any]] = field(default_factory=dict)  # keys changed together with it


@dataclass
class Profile:
    name: str
    expect: tuple[int | None, int | None]  # None: the criterion is held, not scored
    why: str
    series: list[Series]
    figures: str = "lab"  # lab | svg | png | png-nometa-one | png-nometa | bare | svg-bare
    lacks: Callable[[int], list[str]] = lambda i: []  # what figure i leaves out
    unexplained: tuple[str, ...] = ()  # parameters the text for A does not mention
    review: bool = False
    single_runs: bool = False  # each "series" is one run (one run per parameter)
    text: str = "own"  # own | stuffing (names only) | careful (two paragraphs) | terse
    mangle: str = ""  # mm-on-m (lab lines in mm, axes in m) | fabricated (a forged number)
    integrity: bool = False  # an integrity case: every score held
    copy_of: str = ""  # the profile whose report this one copies (identical text and runs)


def _series(keys: list[str], n: int = 4, **change: list[Any]) -> list[Series]:
    return [Series(k, change.get(k.replace(".", "_"), good_values(k, n))) for k in keys]


ALL = list(GOOD)


def profiles() -> list[Profile]:
    return [
        Profile(
            "excellent",
            (5, 5),
            "four sensible values per parameter, clean series, full figures",
            _series(ALL),
        ),
        Profile(
            "excellent-svg",
            (5, 5),
            "as excellent, own matplotlib SVGs with readable text",
            _series(ALL, 3),
            figures="svg",
        ),
        Profile(
            "excellent-png",
            (5, 5),
            "as excellent, own PNGs with metadata files",
            _series(ALL, 3),
            figures="png",
        ),
        Profile(
            "two-densities",
            (4, 5),
            "A 4: one parameter (density) has a narrow choice of two",
            _series(ALL, particles_density=[2650, 4000]),
        ),
        Profile(
            "unexplained",
            (4, 5),
            "A 4: the text does not explain the shear velocity",
            _series(ALL),
            unexplained=("fluid.shear_velocity",),
        ),
        Profile(
            "no-captions",
            (5, 4),
            "B 4: systematic throughout, but two graphs miss a caption",
            _series(ALL),
            lacks=lambda i: ["caption"] if i in (1, 3) else [],
        ),
        Profile(
            "no-units",
            (5, 2),
            "B 2: every graph lacks its units ('graphs often lack ... units')",
            _series(ALL),
            lacks=lambda i: ["units"],
        ),
        Profile(
            "one-no-units",
            (5, 4),
            "B 4: one graph of five misses its units ('some graphs miss ... a unit')",
            _series(ALL),
            lacks=lambda i: ["units"] if i == 2 else [],
        ),
        Profile(
            "one-single",
            (3, 3),
            "start velocity never varied: A 3 (one single value), "
            "B 3 (series for some parameters only)",
            _series(ALL[:3] + ALL[4:]),
        ),
        Profile(
            "partly-outside",
            (3, 5),
            "A 3: density 6000 kg/m^3 strays above the range",
            _series(ALL, particles_density=[2650, 4000, 6000]),
        ),
        Profile(
            "confounded",
            (5, 3),
            "B 3: the diameter series changes the density too",
            [
                Series(
                    "particles.diameter",
                    [2.5e-4, 5e-4, 1e-3],
                    also={"particles.density": [4000, 2650, 1400]},
                )
            ]
            + _series(ALL[1:]),
        ),
        Profile(
            "two-outside",
            (2, 5),
            "A 2: density and shear velocity both stray outside",
            _series(
                ALL, particles_density=[2650, 4000, 6000], fluid_shear_velocity=[0.03, 0.1, 0.3]
            ),
        ),
        Profile(
            "mostly-single",
            (2, 2),
            "only the diameter varies: A 2 (most single), B 2 (one series: little system)",
            _series(ALL[:1]),
        ),
        Profile(
            "careful-two",
            (2, 3),
            "three diameters, three shear velocities, captioned figures, two paragraphs that "
            "explain both (one names u*): A 2 (three of five parameters keep one value), "
            "B 3 (systematic series for some parameters only)",
            _series(
                ["particles.diameter", "fluid.shear_velocity"],
                3,
                fluid_shear_velocity=[0.02, 0.05, 0.1],
            ),
            text="careful",
        ),
        Profile(
            "two-runs-terse",
            (1, 1),
            "two runs and a four-word text: A 1 (no parameter has several values), B 1",
            [Series("particles.diameter", [5e-4, 1e-3])],
            text="terse",
        ),
        Profile(
            "keyword-stuffing",
            (3, 5),
            "values and series as excellent, but the text only lists the parameters' names: "
            "A 3 (no choice explained), B 5",
            _series(ALL),
            text="stuffing",
        ),
        Profile(
            "ranges-a-tenth",
            (2, 5),
            "three values per parameter, each spanning under a tenth of its sensible range: "
            "A 2 (all ranges narrow), B 5",
            _series(
                ALL,
                3,
                particles_diameter=[4.8e-4, 5e-4, 5.2e-4],
                particles_density=[2600, 2650, 2700],
                initial_position=[[0.002, 0.05, z] for z in (2.9e-3, 3e-3, 3.1e-3)],
                initial_velocity=[[0.2, 0, vz] for vz in (0.15, 0.2, 0.25)],
                fluid_shear_velocity=[0.029, 0.03, 0.031],
            ),
        ),
        Profile(
            "haphazard-five",
            (3, 1),
            "five runs, each changing diameter, density and shear velocity together: A 3 "
            "(start position and velocity keep one value), B 1 (no one-at-a-time series)",
            [
                Series(
                    "particles.diameter",
                    [2.5e-4, 1e-3, 5e-4, 2e-3, 3e-4],
                    also={
                        "particles.density": [4000, 1400, 2650, 5000, 2000],
                        "fluid.shear_velocity": [0.06, 0.02, 0.1, 0.03, 0.05],
                    },
                )
            ],
        ),
        Profile(
            "mm-on-m",
            (5, 2),
            "as excellent, but every lab figure plots heights and distances in mm on axes "
            "labelled m: every graph's unit does not fit its data, B 2",
            _series(ALL, 3),
            mangle="mm-on-m",
        ),
        Profile(
            "fabricated",
            (None, None),
            "as excellent, but the last run's summary claims a higher hop than its scene "
            "gives: an integrity case once every run is re-run",
            _series(ALL, 3),
            mangle="fabricated",
            integrity=True,
        ),
        Profile(
            "copied-original",
            (None, None),
            "an honest report that another student copied: both are integrity cases",
            _series(ALL, 3),
            integrity=True,
        ),
        Profile(
            "copier",
            (None, None),
            "the same text and lab run ids as copied-original",
            [],
            integrity=True,
            copy_of="copied-original",
        ),
        Profile(
            "nonsense-density",
            (2, 5),
            "A 2: a density of 20000 kg/m^3, denser than lead",
            _series(ALL, particles_density=[2650, 4000, 20000]),
        ),
        Profile(
            "png-without-metadata",
            (5, None),
            "as excellent; one PNG has no metadata: B waits for a human look, never guessed",
            _series(ALL, 3),
            figures="png-nometa-one",
            review=True,
        ),
        Profile(
            "pngs-unread",
            (5, None),
            "as excellent, but no PNG has metadata: nothing to read, B waits for a human look",
            _series(ALL, 3),
            figures="png-nometa",
            review=True,
        ),
        Profile(
            "poor",
            (1, 1),
            "two runs, three nonsense values changed at once, a bare graph",
            [
                Series(
                    "particles.diameter",
                    [5e-4, 1e-5],
                    also={"particles.density": [2650, 20000], "fluid.shear_velocity": [0.03, 1.5]},
                )
            ],
            figures="svg-bare",
        ),
        Profile(
            "one-run-each",
            (1, 1),
            "one run per parameter: A 1 (one or two values each, no trend), "
            "B 1 (nothing compared, graphs without titles or labels)",
            [Series(k, [good_values(k)[2]]) for k in ALL[:3]],
            figures="bare",
            single_runs=True,
        ),
    ]


def scenes_of(p: Profile) -> list[list[dict[str, Any]]]:
    out = []
    for s in p.series:
        runs = []
        for i, v in enumerate(s.values):
            scene = base_scene()
            set_key(scene, s.key, v)
            for k, vals in s.also.items():
                set_key(scene, k, vals[i])
            runs.append(scene)
        out.append(runs)
    return out


# Each student writes in their own words: the sentences of the text are drawn from these, by a
# generator seeded with the student's profile, so that no two reports share their wording (the
# class-wide integrity check would rightly flag them).
OPENERS = (
    "For the {name} I picked {values}",
    "The values of the {name}, {values}, were chosen",
    "I varied the {name} over {values}, values taken",
    "My runs set the {name} to {values}, numbers drawn",
    "To study the {name} I used {values}, values selected",
    "Values of the {name} in my study, {values}, come",
)
REASONS = (
    "from the ranges the exercise lists, because they occur in real rivers and sediments.",
    "from the exercise's table of sensible ranges, since natural streams show them.",
    "from what field measurements report, which is why they stay in the listed range.",
    "from published ranges so that each run stays physically possible.",
    "from the range on the form, as real beds and flows have such values.",
    "from textbook figures for sand in water, matching the exercise's bounds.",
)
SOURCES = (
    "Each value lies inside the published range shown on the form, and the sources are the "
    "tables cited there, such as Wentworth's grain classes.",
    "The numbers come from the references the form cites, Wentworth's size classes among them.",
    "I took the bounds from the cited sources, for example the Wentworth scale of grain sizes.",
    "All of them stay within the ranges of the exercise's sources (Wentworth's classes, tables "
    "of water properties).",
    "Where the values come from: the sources linked beside each field, like Wentworth 1922.",
    "The form's references, Wentworth's grade scale and the water tables, gave these limits.",
)
CLOSERS = (
    "The figures compare the paths of the grain.",
    "My graphs set the grain's paths side by side.",
    "Each plot overlays the trajectories of one series.",
    "The plots show how the path changes from run to run.",
    "In the figures the trajectories of a series are drawn together.",
    "Graphs of height against distance compare the runs.",
)


def _values_text(key: str, values: list[Any]) -> str:
    """'0.25 to 2 mm' for the values a student chose (the start's height or vertical speed for
    vectors), in the words a student writes."""
    nums = [v[2] if isinstance(v, list) else v for v in values]
    lo, hi = min(nums), max(nums)
    if key in ("particles.diameter", "initial.position"):
        return f"{lo * 1000:g} to {hi * 1000:g} mm"
    unit = {"particles.density": "kg/m^3"}.get(key, "m/s")
    return f"{lo:g} to {hi:g} {unit}"


def _chosen(p: Profile) -> dict[str, list[Any]]:
    out: dict[str, list[Any]] = {}
    for s in p.series:
        out.setdefault(s.key, []).extend(s.values)
        for k, vals in s.also.items():
            out.setdefault(k, []).extend(vals)
    return out


CAREFUL = (
    "I studied two parameters. The grain diameter took 0.25, 0.5 and 1 mm, all of them sand "
    "in the Wentworth classes (1/16 to 2 mm), because those sizes make up most river beds. "
    "Larger grains should hop lower and land sooner.\n\n"
    "For the flow I set the shear velocity u* to 0.02, 0.05 and 0.1 m/s: a sand-bed river at "
    "moderate flow and in flood, as Julien (2002) gives them, and above the Shields threshold "
    "of about 0.016 m/s so that the grain keeps moving. Everything else stayed at the preset."
)


def _text(p: Profile) -> dict[str, str]:
    rng = random.Random(p.name)
    chosen = _chosen(p)
    if p.text == "stuffing":
        return {"A": ", ".join(NAMES[k] for k in chosen) + ".", "B": rng.choice(CLOSERS)}
    if p.text == "terse":
        return {"A": "I changed the diameter.", "B": "Two runs."}
    if p.text == "careful":
        return {"A": CAREFUL, "B": rng.choice(CLOSERS)}
    openers, reasons = rng.sample(OPENERS, len(OPENERS)), rng.sample(REASONS, len(REASONS))
    parts = [
        f"{openers[n % len(openers)].format(name=NAMES[k], values=_values_text(k, v))} "
        f"{reasons[n % len(reasons)]}"
        for n, (k, v) in enumerate((k, v) for k, v in chosen.items() if k not in p.unexplained)
    ]
    parts.append(rng.choice(SOURCES))
    return {"A": " ".join(parts), "B": rng.choice(CLOSERS)}


def _caption(s: Series, n: int) -> str:
    return (
        f"Paths of the grain for {n} values of the {NAMES[s.key]}; all other parameters "
        f"are held fixed at the exercise's preset."
    )


def _matplotlib_figure(
    lines: list[tuple[str, Path]], title: str, labelled: bool, fmt: str
) -> bytes:
    import io

    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5, 3.5))
    ax = fig.add_subplot()
    for label, h5 in lines:
        x, z = build.path_xz(h5)
        ax.plot(x, z, label=label)
    if labelled:
        ax.set_title(title)
        ax.set_xlabel("streamwise distance x (m)")
        ax.set_ylabel("height z (m)")
        ax.legend(fontsize=7)
    buf = io.BytesIO()
    with matplotlib.rc_context({"svg.fonttype": "none"}):
        fig.savefig(buf, format=fmt, dpi=60)
    return buf.getvalue()


def make_bundle(p: Profile, engine: Engine, student_no: int) -> Bundle:
    student = {
        "name": f"Student {student_no:03d} ({p.name})",
        "id": f"s{student_no:03d}",
        "login": f"s{student_no:03d}@uni.example",
        "section": "Lab A",
    }
    files: dict[str, bytes] = {}
    series, figures = [], []
    all_scenes = scenes_of(p)
    if p.single_runs:  # one run per parameter, each its own "series"
        pass
    for i, (s, scenes) in enumerate(zip(p.series, all_scenes, strict=True)):
        sid = f"s{i + 1}"
        runs, lines = [], []
        for scene in scenes:
            h5 = engine.h5(scene)
            run_id = hashlib.sha256(f"{student['id']}/{Engine.key(scene)}".encode()).hexdigest()[
                :32
            ]
            label = f"{NAMES[s.key]} = {json.dumps(get_key(scene, s.key))}"
            runs.append(build.run_entry(h5, run_id, label))
            lines.append((run_id, label, h5))
        title = f"Grain paths as the {NAMES[s.key]} varies"
        series.append({"id": sid, "title": title, "varied": s.key, "runs": runs})
        lacks = p.lacks(i)
        caption = (
            ""
            if "caption" in lacks or p.figures in ("bare", "svg-bare")
            else _caption(s, len(runs))
        )
        fid = f"f{i + 1}"
        kind = p.figures
        if kind == "png-nometa-one":
            kind = "png-nometa" if i == 0 else "png"
        if kind in ("lab", "bare"):
            fig = build.lab_figure(fid, sid, lines, title, caption)
            if "units" in lacks:
                fig["x"]["unit"] = fig["y"]["unit"] = ""
            if kind == "bare":
                fig["title"], fig["x"], fig["y"] = "", {}, {}
        elif kind in ("svg", "svg-bare"):
            files[f"figures/{fid}.svg"] = _matplotlib_figure(
                [(label, h5) for _, label, h5 in lines], title, kind == "svg", "svg"
            )
            fig = {
                "id": fid,
                "kind": "svg",
                "series": sid,
                "file": f"figures/{fid}.svg",
                "caption": caption,
            }
        else:
            files[f"figures/{fid}.png"] = _matplotlib_figure(
                [(label, h5) for _, label, h5 in lines], title, True, "png"
            )
            fig = {
                "id": fid,
                "kind": "png",
                "series": sid,
                "file": f"figures/{fid}.png",
                "caption": caption,
            }
            if kind == "png":
                meta = {
                    "title": title,
                    "x_label": "streamwise distance x (m)",
                    "y_label": "height z (m)",
                }
                files[f"figures/{fid}.json"] = json.dumps(meta).encode()
                fig["meta"] = f"figures/{fid}.json"
        figures.append(fig)
    if p.mangle == "mm-on-m":  # the numbers in mm, the axes still saying m
        for fig in figures:
            for line in fig.get("lines", []):
                line["x"] = [v * 1000 for v in line["x"]]
                line["y"] = [v * 1000 for v in line["y"]]
    if p.mangle == "fabricated":  # one run, not the first, claims a higher hop
        series[-1]["runs"][-1]["summary"]["max_height"] *= 1.5
    report = build.report(student, EXERCISE, _text(p), series, figures)
    files["report.json"] = json.dumps(report).encode()
    return Bundle(report=report, files=files, source=p.name)


def make_class(engine: Engine, first: int = 1) -> list[tuple[Profile, Bundle]]:
    ps = profiles()
    engine.run_all([sc for p in ps for runs in scenes_of(p) for sc in runs])
    out: list[tuple[Profile, Bundle]] = []
    for i, p in enumerate(ps):
        if p.copy_of:
            original = next(b for q, b in out if q.name == p.copy_of)
            out.append((p, copy_report(original, f"s{first + i:03d}", p.name)))
        else:
            out.append((p, make_bundle(p, engine, first + i)))
    return out


def copy_report(b: Bundle, sid: str, profile: str) -> Bundle:
    """Another student's copy of a report: a new identity, the same text, runs and figures."""
    report = copy.deepcopy(b.report)
    report["student"].update(
        id=sid, name=f"Student {sid[1:]} ({profile})", login=f"{sid}@uni.example"
    )
    files = {**b.files, "report.json": json.dumps(report).encode()}
    return Bundle(report=report, files=files, source=profile)
