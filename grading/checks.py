"""The rubric's checks: each criterion's score from 1 to 5 with the evidence behind it.

The rubric (exercises/rubric.json) names the checks of each criterion; the exercise names the
parameters a student studies (its fields, less the run controls under `time.`) and
exercises/ranges.json gives every parameter's sensible range and its source. Nothing of those
files is retyped here: the rules below turn what a report holds into the rubric's levels.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import Any

from grading.bundle import Bundle
from grading.figures import FigureText, read
from sedlab.exercises import NOT_MODEL, flatten

# run controls: how long and how finely a run goes, or a timing study's grid
RUN_CONTROLS = ("time.", "sweep.")
SEVERAL = 3  # "several values": at least three distinct values
NARROW = 0.1  # a spread under a tenth of the sensible range is narrow
FIXED_WORDS = re.compile(
    r"\b(fixed|held|constant|kept|unchanged|same|other(s)? (parameters )?as)\b", re.I
)


@dataclass
class Criterion:
    id: str
    name: str
    score: int
    summary: str
    evidence: list[str] = field(default_factory=list)
    shortcomings: list[str] = field(default_factory=list)
    review: list[str] = field(default_factory=list)
    kind: str = ""  # "values" or "behaviour": which check made it
    override_from: int | None = None  # the grader's score, when an instructor overrode it
    override_reason: str = ""
    done_well: list[str] = field(default_factory=list)  # what the report does well, in words
    to_raise: list[str] = field(default_factory=list)  # what would raise the score, in words

    @property
    def held(self) -> bool:
        """Waits for a human look (a figure the grader could not read) until an override."""
        return bool(self.review) and self.override_from is None


@dataclass
class Grade:
    source: str
    student: dict[str, Any]
    exercise: str = ""
    criteria: list[Criterion] = field(default_factory=list)
    review: list[str] = field(default_factory=list)  # reasons for a human look
    verify: list[str] = field(default_factory=list)  # what --verify found
    # evidence that the work is not the student's own (grading/integrity.py, the re-runs): an
    # integrity case, whose scores are held in every export until the instructor decides
    integrity: list[str] = field(default_factory=list)
    error: str | None = None  # the bundle could not be graded; the text says why
    submitted: str = ""
    notes: list[str] = field(default_factory=list)
    report_id: str = ""  # the service's report id: what an instructor releases
    figures: list[dict[str, str]] = field(default_factory=list)  # id, title, caption, html

    @property
    def total(self) -> int | None:
        if self.error or self.integrity or any(c.held for c in self.criteria):
            return None
        return sum(c.score for c in self.criteria)

    @property
    def held(self) -> bool:
        """Whether the scores wait for the instructor (an integrity case)."""
        return bool(self.integrity)


@dataclass
class Range:
    key: str
    label: str
    unit: str
    source: str
    lo: float | None = None
    hi: float | None = None
    choices: list[Any] | None = None

    def why_out(self, value: Any) -> tuple[str, bool] | None:
        """(why the value is not sensible, whether it is far out), or None when it is."""
        if self.choices is not None:
            return None if value in self.choices else (f"not one of {self.choices}", True)
        if self.lo is None or self.hi is None:
            return None
        numbers = _numbers(value)
        if numbers is None:
            return ("not a number", True)
        worst: tuple[str, bool] | None = None
        for v in numbers:
            if self.lo <= v <= self.hi:
                continue
            width = self.hi - self.lo
            far = v > self.hi + width or v < self.lo - width
            if self.lo > 0:
                far = far or v > 2 * self.hi or v < self.lo / 2
            side = "above" if v > self.hi else "below"
            why = f"{_fmt(v, self.unit)} lies {side} the sensible range {self.span()}"
            if worst is None or (far and not worst[1]):
                worst = (why, far)
        return worst

    def span(self) -> str:
        return f"{_fmt(self.lo, '')} to {_fmt(self.hi, self.unit)}"


def _numbers(value: Any) -> list[float] | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, int | float):
        return [float(value)] if math.isfinite(value) else None
    if isinstance(value, list):
        out: list[float] = []
        for v in value:
            inner = _numbers(v)
            if inner is None:
                return None
            out += inner
        return out
    if isinstance(value, dict):
        parts = [value[k] for k in ("mean", "min", "max") if k in value]
        return _numbers(parts) if parts else None
    return None


def _fmt(value: Any, unit: str) -> str:
    if isinstance(value, float | int) and not isinstance(value, bool):
        text = f"{value:g}"
    elif isinstance(value, list):
        text = "[" + ", ".join(_fmt(v, "") for v in value) + "]"
    else:
        text = json.dumps(value) if not isinstance(value, str) else value
    return f"{text} {unit}".strip() if unit else text


def _canon(value: Any) -> Hashable:
    """A key equal for equal JSON values, 1 and 1.0 apart as JSON writes them apart. Scalars,
    nearly every value of a flattened scene, are keyed without a JSON encoding."""
    if isinstance(value, float):
        return (float, repr(value))
    if value is None or isinstance(value, (bool, int, str)):
        return (type(value), value)
    return json.dumps(value, sort_keys=True)


@dataclass
class Context:
    """What grading one report needs from exercises/: its fields, the ranges, the rubric."""

    exercise: dict[str, Any]
    ranges: dict[str, Any]
    criteria: list[dict[str, Any]]

    @property
    def studied(self) -> list[str]:
        if isinstance(self.exercise.get("study"), list):
            return list(self.exercise["study"])
        return [
            f["key"]
            for f in self.exercise.get("fields", [])
            if not f["key"].startswith(RUN_CONTROLS)
        ]

    def range(self, key: str) -> Range:
        fields = {f["key"]: f for f in self.exercise.get("fields", [])}
        row = self.ranges.get("parameters", {}).get(fields.get(key, {}).get("range", key), {})
        f = fields.get(key, {})
        label = f.get("label") or row.get("label") or key
        out = Range(
            key, label, f.get("unit", row.get("unit", "")), f.get("source", row.get("source", ""))
        )
        if "choices" in f or "choices" in row:
            out.choices = f.get("choices", row.get("choices"))
        elif "min" in f or "min" in row:
            out.lo, out.hi = f.get("min", row.get("min")), f.get("max", row.get("max"))
        return out

    def names(self, key: str) -> list[str]:
        """The words and symbols that name the parameter as the exercise does: its field's label,
        its range's label and symbol ("grain diameter d" gives "grain diameter" and "d"), the
        key's last part in words ("shear velocity"), and "initial velocity" for initial.*."""
        r = self.range(key)
        row = self.ranges.get("parameters", {}).get(key, {})
        head, _, last = key.rpartition(".")
        words = {key, last, last.replace("_", " "), f"{head} {last}".replace("_", " ")}
        for label in (r.label, row.get("label", "")):
            label = re.sub(r"\s*\[[^\]]*\]\s*$", "", label or "").strip()  # "[x, y, z]"
            if not label:
                continue
            words.add(label)
            m = re.match(r"^(.*\S)\s+(\S+)$", label)
            if m and (len(m.group(2)) <= 2 or not m.group(2).isalpha()):
                words.add(m.group(1))
                symbol = m.group(2)
                words |= {symbol, symbol.replace("rho", "\u03c1").replace("mu", "\u03bc")}
                words |= {symbol.replace("*", "_*"), symbol.replace("_", "")}
        others = {w.lower() for k in self.studied if k != key for w in self._plain(k)}
        # a bare last word that ends another parameter's name ("velocity" of "shear velocity")
        # does not name this one
        return sorted(
            {w.lower() for w in words if w and not (" " not in w and _ends_any(w.lower(), others))}
        )

    def _plain(self, key: str) -> set[str]:
        return {key.rsplit(".", 1)[-1].replace("_", " "), self.range(key).label}


def _ends_any(word: str, names: set[str]) -> bool:
    return any(n != word and n.endswith(" " + word) for n in names)


def _pattern(name: str) -> str:
    body = r"\s+".join(re.escape(part) for part in name.split())
    return rf"(?<![\w']){body}(?!\w)"


def named_spans(text: str, ctx: Context, keys: list[str]) -> dict[str, list[tuple[int, int]]]:
    """Where the text names each parameter: word-boundary matches of its names, the longest
    match winning where names overlap (so "shear velocity" names the flow, not the start)."""
    hits = [
        (m.start(), m.end(), key)
        for key in keys
        for name in ctx.names(key)
        for m in re.finditer(_pattern(name), text, re.I)
    ]
    hits.sort(key=lambda h: (h[0] - h[1], h[0]))
    taken: list[tuple[int, int]] = []
    out: dict[str, list[tuple[int, int]]] = {k: [] for k in keys}
    for a, b, key in hits:
        if all(b <= x or a >= y for x, y in taken):
            taken.append((a, b))
            out[key].append((a, b))
    return out


def _mentions(text: str, names: list[str]) -> bool:
    return any(re.search(_pattern(n), text, re.I) for n in names)


SENTENCE_END = re.compile(r"(?<=[.!?;])\s+|\n\s*\n")
VALUE = re.compile(r"\d")
YEAR = re.compile(r"\b(19|20)\d\d\b(?!\s*(kg|g/|m\b|mm|\u00b5m|um))")  # a source's year
# a reason or a source: a connective that gives one, or where values come from
REASON = re.compile(
    r"\b(because|since|so that|in order to|which is why|why|reasons?|typical(ly)?|occurs?|"
    r"occurring|found in|observed|measured|measurements?|textbooks?|realistic|real|natural|"
    r"nature|rivers?|streams?|"
    r"floods?|physically|sensible|sources?|references?|cited?|tables?|according to|handbook|"
    r"literature|published|wentworth|shields|julien|(19|20)\d\d)\b",
    re.I,
)


def explained(text: str, ctx: Context, keys: list[str]) -> dict[str, bool]:
    """Per parameter: whether a sentence that names it, with the sentence after it, gives a
    value or range (a number) and a reason or source. A list of names explains nothing."""
    bounds = [0] + [m.end() for m in SENTENCE_END.finditer(text)] + [len(text)]
    sentences = [(bounds[i], bounds[i + 1]) for i in range(len(bounds) - 1)]
    spans = named_spans(text, ctx, keys)
    out = {}
    for key in keys:
        ok = False
        for a, _ in spans[key]:
            i = max(n for n, (x, _) in enumerate(sentences) if x <= a)
            window = text[sentences[i][0] : sentences[min(i + 1, len(sentences) - 1)][1]]
            if VALUE.search(YEAR.sub("", window)) and REASON.search(window):
                ok = True
                break
        out[key] = ok
    return out


def runs_of(bundle: Bundle) -> list[dict[str, Any]]:
    seen: dict[str, dict[str, Any]] = {}
    for s in bundle.report["series"]:
        for r in s["runs"]:
            seen.setdefault(r["id"], r)
    return list(seen.values())


# ---------------------------------------------------------------- A: choice of values


def choice_of_values(ctx: Context, bundle: Bundle, crit: dict[str, Any]) -> Criterion:
    runs = runs_of(bundle)
    scenes = [flatten(r["scene"]) for r in runs]
    varied = (
        sorted(
            {
                k
                for k in set().union(*scenes)
                if not k.startswith(NOT_MODEL + RUN_CONTROLS)
                and len({_canon(s.get(k)) for s in scenes}) > 1
            }
        )
        if scenes
        else []
    )
    params = list(dict.fromkeys(ctx.studied + varied))
    text = bundle.report["text"].get(crit["id"], "")
    told = explained(text, ctx, params)
    evidence: list[str] = []
    single, outside, far, narrow, unexplained = [], [], [], [], []
    if not runs:
        return Criterion(
            crit["id"],
            crit["criterion"],
            1,
            "the report holds no runs",
            ["The report lists no runs, so no parameter values were chosen."],
            ["no runs in the report"],
            kind="values",
        )
    counts: dict[str, int] = {}
    for key in params:
        r = ctx.range(key)
        values: dict[Hashable, Any] = {}
        for s in scenes:
            if key in s:
                values.setdefault(_canon(s[key]), s[key])
        counts[key] = len(values)
        shown = ", ".join(_fmt(v, "") for v in values.values())
        line = f"{r.label}: {len(values)} value{'s' if len(values) != 1 else ''}"
        line += f" ({shown}{' ' + r.unit if r.unit else ''})" if values else " (not set in any run)"
        bad = [(v, why) for v in values.values() if (why := r.why_out(v))]
        notes = []
        if len(values) <= 1:
            single.append(key)
            notes.append("only one value, so the report cannot show how this parameter matters")
        if bad:
            outside.append(key)
            if any(w[1] for _, w in bad):
                far.append(key)
            for _, (why, is_far) in bad:
                kind = "far outside anything rivers or sediments show" if is_far else "outside"
                notes.append(f"{why} ({kind}; the range comes from: {r.source})")
        elif values and r.lo is not None:
            notes.append(f"all inside the sensible range {r.span()}")
        if len(values) > 1 and not bad:
            if len(values) < SEVERAL:
                narrow.append(key)
                notes.append(
                    f"only {len(values)} values; several (at least {SEVERAL}) show a trend"
                )
            elif (spread := _spread(list(values.values()), r)) is not None and spread < NARROW:
                narrow.append(key)
                notes.append(f"a narrow range: the values span {spread:.0%} of the sensible range")
            if not told[key]:
                unexplained.append(key)
                notes.append(
                    f"your text for {crit['id']} does not explain this choice: no sentence that "
                    f"names the {r.label.lower()} gives its values with a reason or a source"
                )
            else:
                notes.append("your text gives these values with a reason or a source")
        evidence.append(line + (": " + "; ".join(notes) if notes else ""))
    n = len(params)
    shortcomings = (
        ["a parameter with a single value"] * bool(single)
        + ["values outside the sensible ranges"] * bool(outside)
        + ["physically nonsense values"] * bool(far)
        + ["few values or a narrow range"] * bool(narrow)
        + ["choice of values not explained"] * bool(unexplained)
    )
    few = [k for k in params if counts[k] < SEVERAL]
    levels: list[tuple[int, str]] = [
        (5, "several sensible values for every parameter, each choice explained")
    ]
    if len(single) == n or len(far) >= 2 or (far and len(single) > n / 2):
        levels.append((1, "one value per parameter or physically nonsense values"))
    elif len(few) == n:
        levels.append((1, f"no parameter has several (at least {SEVERAL}) values: no trend shows"))
    elif len(few) > n / 2:
        levels.append((2, "most parameters have one or two values only"))
    elif len(outside) >= 2:
        levels.append((2, "several parameters have values outside the sensible ranges"))
    elif far:
        levels.append((2, "a parameter has physically nonsense values"))
    elif single:
        levels.append((3, f"{_labels(ctx, single)} has a single value"))
    elif outside:
        levels.append((3, f"{_labels(ctx, outside)} strays outside its sensible range"))
    if narrow:
        levels.append(
            (
                in_proportion(len(narrow) / n),
                f"{len(narrow)} of {n} parameters have few values or a narrow range "
                f"({_labels(ctx, narrow)})",
            )
        )
    if unexplained:
        # the values may be sensible; only the why is missing: 4 for one parameter, else 3
        levels.append(
            (
                4 if len(unexplained) == 1 else 3,
                f"the choice of values is not explained for {len(unexplained)} of {n} "
                f"parameters ({_labels(ctx, unexplained)})",
            )
        )
    score, summary = min(levels, key=lambda x: x[0])
    good = [k for k in params if k not in single + outside + narrow + unexplained]
    well = [f"several sensible values, explained, for the {_labels(ctx, good)}"] * bool(good)
    raise_ = (
        [f"try several values of the {_labels(ctx, single)}"] * bool(single)
        + [f"keep the {_labels(ctx, outside)} within the sensible range the form shows"]
        * bool(outside)
        + [
            f"spread the {_labels(ctx, narrow)} over at least {SEVERAL} values across more of "
            "the sensible range"
        ]
        * bool(narrow)
        + [
            f"say in your text which values of the {_labels(ctx, unexplained)} you chose, and "
            "why or where they come from"
        ]
        * bool(unexplained)
    )
    return Criterion(
        crit["id"],
        crit["criterion"],
        score,
        summary,
        evidence,
        shortcomings,
        kind="values",
        done_well=well,
        to_raise=raise_,
    )


def in_proportion(share: float) -> int:
    """The level a shortcoming shared by `share` of the parameters or graphs allows: one in
    five a 4, two or three in five a 3, four or all a 2."""
    return 5 - min(3, math.ceil(3 * share - 1e-9)) if share > 0 else 5


def _labels(ctx: Context, keys: list[str]) -> str:
    """Parameters as the exercise names them, never raw keys."""
    return ", ".join(ctx.range(k).label.lower() for k in keys)


def _spread(values: list[Any], r: Range) -> float | None:
    """How much of the sensible range the values span, per component, the widest component.

    Ranges of positive numbers span orders of magnitude (sand from 1/16 to 2 mm), so there the
    spread is measured on a log scale; ranges that hold zero or negatives on a linear one.
    """
    if r.lo is None or r.hi is None or r.hi <= r.lo:
        return None
    rows = [_numbers(v) for v in values]
    if any(x is None for x in rows) or len({len(x) for x in rows if x}) != 1:  # type: ignore[arg-type]
        return None
    best = 0.0
    for col in zip(*rows, strict=True):  # type: ignore[misc]
        lo, hi = min(col), max(col)
        if r.lo > 0 and lo > 0:
            best = max(best, math.log(hi / lo) / math.log(r.hi / r.lo))
        else:
            best = max(best, (hi - lo) / (r.hi - r.lo))
    return best


# ---------------------------------------------------------------- B: behaviour shown


@dataclass
class SeriesView:
    id: str
    title: str
    runs: list[dict[str, Any]]
    varied: list[str]
    clean: bool
    note: str


def _series(ctx: Context, s: dict[str, Any]) -> SeriesView:
    scenes = [flatten(r["scene"]) for r in s["runs"]]
    keys = set().union(*scenes) if scenes else set()
    varied = sorted(
        k
        for k in keys
        if not k.startswith(NOT_MODEL) and len({_canon(sc.get(k)) for sc in scenes}) > 1
    )
    title = s.get("title") or s["id"]
    if len(s["runs"]) < 2:
        return SeriesView(
            s["id"], title, s["runs"], varied, False, "one run only: nothing is compared"
        )
    if not varied:
        return SeriesView(
            s["id"], title, s["runs"], varied, False, "its runs all have the same scene"
        )
    if len(varied) == 1:
        key = varied[0]
        note = f"varies the {ctx.range(key).label.lower()} alone; everything else is held fixed"
        claim = s.get("varied")
        if claim and claim != key:
            note += f" (the report says it varies the {ctx.range(claim).label.lower()})"
        return SeriesView(s["id"], title, s["runs"], varied, True, note)
    labels = [ctx.range(k).label.lower() for k in varied]
    pairs = []
    for a, b in zip(s["runs"], s["runs"][1:], strict=False):
        fa, fb = flatten(a["scene"]), flatten(b["scene"])
        diff = [k for k in varied if _canon(fa.get(k)) != _canon(fb.get(k))]
        if len(diff) > 1:
            pairs.append(
                f"from run {a.get('label') or a['id']} to run {b.get('label') or b['id']} "
                f"the {' and the '.join(ctx.range(k).label.lower() for k in diff)} change together"
            )
    note = f"changes {len(varied)} parameters at once: {', '.join(labels)}"
    if pairs:
        note += "; " + "; ".join(pairs)
    return SeriesView(s["id"], title, s["runs"], varied, False, note)


def _figure_lacks(fig: FigureText, ctx: Context, series: SeriesView | None) -> list[str]:
    lacks = []
    if not fig.title:
        lacks.append("a title")
    if not fig.x_label:
        lacks.append("an x-axis label")
    if not fig.y_label:
        lacks.append("a y-axis label")
    if fig.x_label and not fig.x_unit:
        lacks.append("the unit on the x axis")
    if fig.y_label and not fig.y_unit:
        lacks.append("the unit on the y axis")
    if len(fig.caption.split()) < 3:
        lacks.append("a caption")
    elif series is not None and series.clean:
        if not _mentions(fig.caption, ctx.names(series.varied[0])):
            lacks.append("a caption that names the varied parameter")
        if not FIXED_WORDS.search(fig.caption):
            lacks.append("a caption that says what was held fixed")
    return lacks


LABEL_PARTS = ("a title", "an x-axis label", "a y-axis label")
UNIT_PARTS = ("the unit on the x axis", "the unit on the y axis")
WRONG_UNIT = "a unit that fits its data"
# SI factor of the units a lab figure's axes carry
SCALE = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "\u00b5m": 1e-6, "\u03bcm": 1e-6, "km": 1e3}
# the run's summary number (grading/summary.py) each plotted quantity must agree with
AGAINST = {"z": "max_height", "x": "final_x"}


def data_check(fig: dict[str, Any], runs: dict[str, dict[str, Any]]) -> list[tuple[str, str]]:
    """A lab figure's numbers against the runs it names: the largest plotted value of each line
    against its run's own summary (highest point for z, distance travelled for x). ("scale",
    why) when they differ by a power of ten (the axis's unit does not fit its numbers), ("data",
    why) when the plotted heights are higher than the run ever went."""
    out = []
    for axis in ("x", "y"):
        spec = fig.get(axis) or {}
        quantity, unit = spec.get("quantity", ""), (spec.get("unit") or "").strip()
        if quantity not in AGAINST or unit not in SCALE:
            continue
        ratios = []
        for line in fig.get("lines", []):
            ref = (runs.get(line.get("run", "")) or {}).get("summary", {}).get(AGAINST[quantity])
            values = [v for v in line.get(axis) or [] if isinstance(v, int | float)]
            if isinstance(ref, int | float) and ref > 1e-9 and values and max(values) > 0:
                ratios.append(max(values) * SCALE[unit] / ref)
        # thinned lines may miss a peak, so lower is fine; a periodic box wraps x
        for q in ratios:
            k = round(math.log10(q))
            if k != 0 and 0.5 <= q / 10**k <= 1.01 and (k > 0 or quantity == "z"):
                out.append(
                    (
                        "scale",
                        f"its {axis} values are {10**k:g} times what the runs it names give "
                        f"in {unit}: the unit on the axis does not fit its numbers",
                    )
                )
                break
            if quantity == "z" and q > 1.01 and k == 0:
                out.append(
                    (
                        "data",
                        f"it plots heights up to {q:.2f} times the highest point of the run "
                        "it names: its data are not that run's",
                    )
                )
                break
    return out


def behaviour(ctx: Context, bundle: Bundle, crit: dict[str, Any]) -> Criterion:
    views = [_series(ctx, s) for s in bundle.report["series"]]
    by_run = {r["id"]: v for v in views for r in v.runs}
    run_entries = {r["id"]: r for v in views for r in v.runs}
    by_id = {v.id: v for v in views}
    evidence, review, well, raise_ = [], [], [], []
    for v in views:
        evidence.append(
            f"Series {v.title!r} ({len(v.runs)} run{'s' if len(v.runs) != 1 else ''}): {v.note}"
        )
    covered = [k for k in ctx.studied if any(v.clean and v.varied == [k] for v in views)]
    missing_keys = [k for k in ctx.studied if k not in covered]
    for k in missing_keys:
        evidence.append(f"{ctx.range(k).label}: no series varies it on its own")
    if covered:
        well.append(f"you varied {len(covered)} of {len(ctx.studied)} parameters on their own")
    if missing_keys:
        raise_.append(
            "add a series of runs that changes only the "
            + _labels(ctx, missing_keys)
            + ", keeping everything else as it was"
        )
    confounded = [v for v in views if len(v.varied) > 1 and len(v.runs) > 1]
    if confounded:
        raise_.append(
            "in a series change one parameter only; "
            + "; ".join(f"series {v.title!r} changes {_labels(ctx, v.varied)}" for v in confounded)
        )
    raw = bundle.report["figures"]
    figs = [read(f, bundle) for f in raw]
    readable: list[tuple[FigureText, list[str]]] = []
    labelled = complete = 0
    shown: set[str] = set()
    for fig, spec in zip(figs, raw, strict=True):
        series = by_id.get(fig.series or "") or next(
            (by_run[r] for r in fig.runs if r in by_run), None
        )
        if series:
            shown.add(series.id)
        name = f"Figure {fig.title or fig.id!r}" + (f" (series {series.title!r})" if series else "")
        if not fig.readable:
            review.append(f"{name}: {fig.why_unreadable}; a person should look at it")
            evidence.append(f"{name}: not read, {fig.why_unreadable}; waits for a human look")
            continue
        lacks = _figure_lacks(fig, ctx, series)
        for kind, why in data_check(spec, run_entries) if spec.get("kind") == "lab" else []:
            evidence.append(f"{name}: {why}")
            if kind == "scale":
                lacks.append(WRONG_UNIT)
            else:
                review.append(f"{name}: {why}; a person should look at it")
        readable.append((fig, lacks))
        if not any(p in lacks for p in LABEL_PARTS):
            labelled += 1
        if not lacks:
            complete += 1
        missing = [r for r in fig.runs if r not in by_run]
        extra = (
            f"; it plots runs the report does not list ({', '.join(missing)})" if missing else ""
        )
        evidence.append(
            f"{name}: "
            + (
                f"lacks {', '.join(lacks)}"
                if lacks
                else "has a title, labelled axes with units and a caption"
            )
            + extra
        )
    unshown = [v for v in views if v.clean and v.id not in shown]
    for v in unshown:
        evidence.append(f"Series {v.title!r}: no figure shows it")
    n_runs = len(by_run)
    need = len(ctx.studied)
    all_lacks = [lack for _, lacks in readable for lack in lacks]
    no_unit = [f for f, lacks in readable if any(x in UNIT_PARTS + (WRONG_UNIT,) for x in lacks)]
    shortcomings = (
        ["two parameters changed at once in a series"] * bool(confounded)
        + ["a parameter not covered by a one-at-a-time series"] * (len(covered) < need)
        + ["figure without a title"] * ("a title" in all_lacks)
        + ["figure without axis labels"] * any("label" in x for x in all_lacks)
        + ["figure without units"] * any(x in UNIT_PARTS for x in all_lacks)
        + ["figure whose unit does not fit its data"] * (WRONG_UNIT in all_lacks)
        + ["figure without a caption"] * ("a caption" in all_lacks)
        + ["caption does not name the varied or the fixed parameters"]
        * any(x.startswith("a caption that") for x in all_lacks)
        + ["series without a figure"] * bool(unshown)
        + ["no figures"] * (not figs)
        + ["figure needs a human look"] * bool(review)
    )
    n_fig = len(readable)
    levels: list[tuple[int, str]] = [
        (5, "every parameter varied on its own, every graph titled, labelled and captioned")
    ]
    if n_runs <= 2:
        levels.append((1, "one or two runs: no systematic investigation"))
    elif not figs:
        levels.append((1, "no figures"))
    elif not covered:
        levels.append((1, "no series changes one parameter alone: no systematic investigation"))
    elif len(covered) < min(2, need):
        levels.append((2, f"a one-at-a-time series for only {len(covered)} of {need} parameters"))
    elif confounded:
        levels.append((3, "a series changes two parameters at once"))
    elif len(covered) < need:
        levels.append((3, f"series for {len(covered)} of {need} parameters"))
    if n_fig and labelled == 0 and not any(f.title for f, _ in readable):
        levels.append((1, "the graphs carry no titles or labels"))
    elif n_fig and labelled < n_fig:
        levels.append(
            (
                2 if labelled / n_fig < 0.5 else 3,
                f"{n_fig - labelled} of {n_fig} graphs lack a title or an axis label",
            )
        )
    if no_unit:
        levels.append(
            (
                in_proportion(len(no_unit) / n_fig),
                f"{len(no_unit)} of {n_fig} graphs lack a unit or carry one that does not fit "
                "their data",
            )
        )
    if unshown or any(x.startswith("a caption") for x in all_lacks):
        levels.append((4, "a series has no figure" if unshown else "some graphs miss a caption"))
    score, summary = min(levels, key=lambda x: x[0])
    if review:
        summary = (
            f"waits for a human look at {len(review)} figure(s) the grader could not judge; "
            + ("of the rest: " + summary if n_fig else "no other figure was read")
        )
    if n_fig and complete:
        well.append(
            f"{complete} of {n_fig} graphs have a title, labelled axes with units and a caption"
        )
    if no_unit:
        raise_.append("write the unit on both axes of every graph, in the unit its numbers are in")
    if any(x.startswith("a caption") for x in all_lacks):
        raise_.append(
            "give every graph a caption that names the parameter varied and says the others "
            "were held fixed"
        )
    if unshown:
        raise_.append("show every series in a graph")
    return Criterion(
        crit["id"],
        crit["criterion"],
        score,
        summary,
        evidence,
        shortcomings,
        review,
        kind="behaviour",
        done_well=well,
        to_raise=raise_,
    )


CHECKS: dict[frozenset[str], Callable[[Context, Bundle, dict[str, Any]], Criterion]] = {
    frozenset({"values_in_ranges", "values_per_parameter"}): choice_of_values,
    frozenset({"one_at_a_time", "figures_labelled"}): behaviour,
}


def checker(crit: dict[str, Any]) -> Callable[[Context, Bundle, dict[str, Any]], Criterion]:
    wanted = frozenset(crit.get("checks", []))
    for names, fn in CHECKS.items():
        if wanted and wanted <= names:
            return fn
    raise ValueError(
        f"rubric criterion {crit.get('id')} names checks {sorted(wanted)} the grader does not know"
    )
