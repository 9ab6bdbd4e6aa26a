"""The grader's outputs: gradebook CSV, one feedback page per student, a class summary.

Gradebook layout (README.md): Canvas's identity columns first (Student, ID, SIS User ID,
SIS Login ID, Section), then per criterion "<id> score" (a number), "Total", then the text
columns ("<id> feedback", "Override", "Status"). Canvas offers to ignore the text columns on
import; Moodle maps "SIS Login ID" (or "ID") to a user field, the score columns to grade items
and the feedback columns to their feedback.
"""

from __future__ import annotations

import csv
import html
import io
import json
import re
from collections import Counter
from pathlib import Path
from typing import Any

from grading.checks import Grade

IDENTITY = ["Student", "ID", "SIS User ID", "SIS Login ID", "Section"]


def criteria_ids(grades: list[Grade]) -> list[str]:
    return list(dict.fromkeys(c.id for g in grades for c in g.criteria))


def status(g: Grade) -> str:
    if g.error:
        return f"not graded: {g.error}"
    if g.held:
        return "integrity case, scores held: " + "; ".join(dict.fromkeys(g.integrity))
    waiting = [c.id for c in g.criteria if c.held]
    if waiting:
        return (
            f"needs a human look, {' and '.join(waiting)} held until the instructor decides: "
            + "; ".join(dict.fromkeys(g.review))
        )
    return "graded"


COMMENTS = Path(__file__).with_name("comments.json")


def load_comments(path: Path = COMMENTS) -> dict[str, dict[str, list[dict[str, str]]]]:
    """The comment bank (grading/comments.json or the instructor's own copy)."""
    data = json.loads(path.read_text(encoding="utf-8"))
    return data.get("criteria", {})


def bank_comment(c: Any, bank: dict[str, dict[str, list[dict[str, str]]]] | None) -> str:
    """The bank's comment for the criterion's level: the first whose `when` is one of its
    shortcomings, else the first without one."""
    options = (bank or {}).get(c.id, {}).get(str(c.score), [])
    hit = next((o for o in options if o.get("when") in c.shortcomings), None)
    hit = hit or next((o for o in options if not o.get("when")), None)
    return hit["text"] if hit else ""


def _sentence(text: str) -> str:
    text = text.strip()
    return text[:1].upper() + text[1:] + ("" if text.endswith(".") else ".") if text else ""


def comment(c: Any, bank: dict[str, dict[str, list[dict[str, str]]]] | None = None) -> str:
    """A criterion's feedback in plain words: score, why, what went well, what would raise it."""
    if c.held:
        return "Waiting for your instructor's look at figures the grader could not read."
    parts = [f"{c.score}/5: {_sentence(c.summary)}"]
    if picked := bank_comment(c, bank):
        parts.append(_sentence(picked))
    if c.done_well:
        parts.append("Done well: " + "; ".join(c.done_well) + ".")
    if c.to_raise and c.score < 5:
        parts.append("To raise the score: " + "; ".join(c.to_raise) + ".")
    if c.override_from is not None:
        parts.append(
            f"Score set by the instructor (the grader gave {c.override_from}): "
            f"{_sentence(c.override_reason)}"
        )
    return " ".join(parts)


def rows(
    grades: list[Grade], bank: dict[str, Any] | None = None
) -> tuple[list[str], list[dict[str, Any]]]:
    ids = criteria_ids(grades)
    header = IDENTITY + [f"{i} score" for i in ids] + ["Total"] + [f"{i} feedback" for i in ids]
    header += ["Override", "Status"]
    out = []
    for g in grades:
        s = g.student
        row: dict[str, Any] = {
            "Student": s.get("name", ""),
            "ID": s.get("id", ""),
            "SIS User ID": s.get("sis_id", ""),
            "SIS Login ID": s.get("login") or s.get("email", ""),
            "Section": s.get("section", ""),
            "Total": "" if g.total is None or g.held else g.total,
            "Status": status(g),
        }
        by_id = {c.id: c for c in g.criteria}
        overrides = []
        for i in ids:
            c = by_id.get(i)
            row[f"{i} score"] = "" if c is None or g.held or c.held else c.score
            row[f"{i} feedback"] = (
                "" if c is None else "held for the instructor" if g.held else comment(c, bank)
            )
            if c is not None and c.override_from is not None:
                overrides.append(f"{i}: {c.override_from} -> {c.score} ({c.override_reason})")
        row["Override"] = "; ".join(overrides)
        out.append(row)
    return header, out


def gradebook_csv(grades: list[Grade], bank: dict[str, Any] | None = None) -> str:
    header, table = rows(grades, bank)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=header, lineterminator="\r\n")
    writer.writeheader()
    writer.writerows(table)
    return buf.getvalue()


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]+", "-", text).strip("-")[:60] or "student"


def page_names(grades: list[Grade]) -> list[str]:
    """A file name per grade, made only of safe characters and unique in the batch."""
    seen: Counter[str] = Counter()
    names = []
    for g in grades:
        base = (
            _slug(f"{g.student.get('id') or ''}-{g.student.get('name') or ''}")
            if not g.error
            else "unreadable-" + _slug(g.student.get("name", ""))
        )
        seen[base] += 1
        names.append(f"{base}.html" if seen[base] == 1 else f"{base}-{seen[base]}.html")
    return names


STYLE = """body{font-family:system-ui,sans-serif;max-width:52rem;margin:2rem auto;padding:0 1rem;
line-height:1.45;color:#1b1b1b}h1{font-size:1.5rem}h2{font-size:1.15rem;margin-top:1.6rem}
.score{font-size:1.3rem;font-weight:bold}
.note{background:#fff5d6;padding:.5rem .8rem;border-radius:4px}
.err{background:#fde2e2;padding:.5rem .8rem;border-radius:4px}table{border-collapse:collapse}
td,th{border:1px solid #ccc;padding:.25rem .6rem;text-align:left}
blockquote{color:#444;margin-left:1rem}
figure{display:inline-block;vertical-align:top;margin:.4rem .8rem .8rem 0;max-width:24rem}
figcaption{font-size:.85rem;color:#333}.thumbs img,.thumbs svg{max-width:9rem;height:auto}
.thumbs figure{max-width:9.5rem;margin:.2rem}"""


def _page(title: str, body: str) -> str:
    return (
        f'<!doctype html>\n<html lang="en"><head><meta charset="utf-8"><title>'
        f"{html.escape(title)}</title><style>{STYLE}</style></head><body>\n{body}\n</body></html>\n"
    )


def figures_html(g: Grade, evidence: list[str] | None = None, thumbs: bool = False) -> str:
    """The student's figures inline, each with the evidence lines that speak of it."""
    e = html.escape
    out = []
    for f in g.figures:
        about = [x for x in evidence or [] if _names_figure(x, f)]
        notes = "".join(f"<br>{e(x)}" for x in about)
        caption = e(f.get("caption") or f["title"])
        out.append(f"<figure>{f['html']}<figcaption>{caption}{notes}</figcaption></figure>")
    cls = ' class="thumbs"' if thumbs else ""
    return f"<div{cls}>{''.join(out)}</div>" if out else ""


def _names_figure(line: str, f: dict[str, str]) -> bool:
    return line.startswith((f"Figure {f['title']!r}", f"Figure {f['id']!r}"))


def feedback_html(
    g: Grade,
    levels: dict[str, dict[str, str]] | None = None,
    bank: dict[str, Any] | None = None,
    summary_link: str = "../summary.html",
    summary_text: str = "Class summary",
) -> str:
    e = html.escape
    who = g.student.get("name", "")
    parts = [f"<h1>Feedback for {e(who)}</h1>"]
    if summary_link:
        parts.append(f'<p><a href="{e(summary_link, True)}">{e(summary_text)}</a></p>')
    parts.append(
        f"<p>Exercise: {e(g.exercise or 'unknown')}. Submission: {e(g.source)}"
        + (f", submitted {e(g.submitted)}" if g.submitted else "")
        + ".</p>"
    )
    if g.error:
        parts.append(f'<p class="err">This submission could not be graded: {e(g.error)}</p>')
        return _page(f"Feedback: {who}", "\n".join(parts))
    if g.held:
        parts.append(
            '<p class="note">Your scores are held until your instructor has looked at this '
            "report with you: the grader found work in it that it could not tell apart from "
            "another report's, or numbers its runs do not give.</p>"
        )
        return _page(f"Feedback: {who}", "\n".join(parts))
    total = g.total
    parts.append(
        f'<p class="score">Total: {total} of {5 * len(g.criteria)}</p>'
        if total is not None
        else '<p class="score">Total: waiting for your instructor (see below)</p>'
    )
    shown_figures = False
    for c in g.criteria:
        score = "waiting for a human look" if c.held else f"{c.score} of 5"
        parts.append(f"<h2>{e(c.name)}: {score}</h2>")
        parts.append(f"<p>{e(_sentence(c.summary))}</p>")
        if picked := bank_comment(c, bank):
            parts.append(f"<p>{e(_sentence(picked))}</p>")
        if c.done_well:
            parts.append("<p>Done well:</p><ul>")
            parts += [f"<li>{e(_sentence(x))}</li>" for x in c.done_well]
            parts.append("</ul>")
        if c.to_raise and (c.score < 5 or c.held):
            parts.append("<p>What would raise the score:</p><ul>")
            parts += [f"<li>{e(_sentence(x))}</li>" for x in c.to_raise]
            parts.append("</ul>")
        level = (levels or {}).get(c.id, {}).get(str(c.score))
        if level and not c.held:
            parts.append(
                f"<p>What this level of the rubric says:</p><blockquote>{e(level)}</blockquote>"
            )
        if c.override_from is not None:
            parts.append(
                f'<p class="note">Your instructor set this score (the grader gave '
                f"{c.override_from}): {e(c.override_reason)}</p>"
            )
        parts.append("<p>What the grader found:</p><ul>")
        parts += [f"<li>{e(x)}</li>" for x in c.evidence]
        parts.append("</ul>")
        if c.kind == "behaviour" and g.figures:
            parts.append("<p>Your figures, with what the grader found in each:</p>")
            parts.append(figures_html(g, c.evidence))
            shown_figures = True
    if g.figures and not shown_figures:
        parts.append("<h2>Your figures</h2>" + figures_html(g))
    if g.verify:
        parts.append(
            "<h2>Re-run check</h2><ul>" + "".join(f"<li>{e(x)}</li>" for x in g.verify) + "</ul>"
        )
    if g.review or g.notes:
        parts.append("<h2>Notes</h2><ul>")
        parts += [f"<li>{e(x)}</li>" for x in dict.fromkeys(g.review + g.notes)]
        parts.append("</ul>")
    return _page(f"Feedback: {who}", "\n".join(parts))


def summary_data(grades: list[Grade], pages: list[str] | None = None) -> dict[str, Any]:
    """The class's numbers; with `pages` (page_names) each student's row links to its page."""
    graded = [g for g in grades if not g.error and not g.held]
    ids = criteria_ids(grades)
    dist = {i: {str(s): 0 for s in range(1, 6)} for i in ids}
    short: Counter[str] = Counter()
    for g in graded:
        for c in g.criteria:
            if not c.held:
                dist[c.id][str(c.score)] += 1
            short.update(set(c.shortcomings))
    totals = [g.total for g in graded if g.total is not None]
    return {
        "submissions": len(grades),
        "graded": len(graded),
        "not_graded": [{"source": g.source, "why": g.error} for g in grades if g.error],
        "needs_review": [g.student.get("name", "") for g in graded if g.review],
        "integrity": [
            {
                "student": g.student.get("name", ""),
                "id": g.student.get("id", ""),
                "why": g.integrity,
            }
            for g in grades
            if g.held
        ],
        "students": [
            {
                "student": g.student.get("name", ""),
                "id": g.student.get("id", ""),
                "page": f"feedback/{pages[n]}" if pages else "",
                "scores": {c.id: None if g.held or c.held else c.score for c in g.criteria},
                "total": g.total,
                "status": status(g),
            }
            for n, g in enumerate(grades)
        ],
        "scores": dist,
        "totals": dict(sorted(Counter(totals).items())),
        "mean_total": round(sum(totals) / len(totals), 2) if totals else None,
        "shortcomings": short.most_common(),
    }


def _students_html(data: dict[str, Any], grades: list[Grade] | None) -> list[str]:
    """A row per student: a link to the feedback page, the scores, the figures inline."""
    e = html.escape
    ids = list(data["scores"])
    parts = [
        "<h2>Students</h2><table><tr><th>student</th>"
        + "".join(f"<th>{e(i)}</th>" for i in ids)
        + "<th>total</th><th>status</th><th>figures</th></tr>"
    ]
    for n, x in enumerate(data.get("students", [])):
        name = e(x["student"] or x["id"])
        link = f'<a href="{e(x["page"], True)}">{name}</a>' if x["page"] else name
        cells = "".join(
            f"<td>{'held' if x['scores'].get(i) is None else x['scores'][i]}</td>" for i in ids
        )
        total = "" if x["total"] is None else x["total"]
        figs = figures_html(grades[n], thumbs=True) if grades else ""
        parts.append(
            f"<tr><td>{link}</td>{cells}<td>{total}</td><td>{e(x['status'])}</td>"
            f"<td>{figs}</td></tr>"
        )
    parts.append("</table>")
    return parts


def summary_html(data: dict[str, Any], grades: list[Grade] | None = None) -> str:
    e = html.escape
    parts = [
        "<h1>Class summary</h1>",
        f"<p>{data['graded']} of {data['submissions']} submissions graded; mean total "
        f"{data['mean_total']}.</p>",
        "<h2>Score distribution</h2>",
    ]
    parts.append(
        "<table><tr><th>criterion</th>" + "".join(f"<th>{s}</th>" for s in range(1, 6)) + "</tr>"
    )
    for cid, counts in data["scores"].items():
        parts.append(
            f"<tr><td>{e(cid)}</td>"
            + "".join(f"<td>{counts[str(s)]}</td>" for s in range(1, 6))
            + "</tr>"
        )
    parts.append("</table><h2>Most common shortcomings</h2><ol>")
    parts += [
        f"<li>{e(what)}: {n} report{'s' if n != 1 else ''}</li>" for what, n in data["shortcomings"]
    ]
    parts.append("</ol>")
    if data["not_graded"]:
        parts.append("<h2>Not graded</h2><ul>")
        parts += [f"<li>{e(x['source'])}: {e(x['why'] or '')}</li>" for x in data["not_graded"]]
        parts.append("</ul>")
    if data["integrity"]:
        parts.append("<h2>Integrity cases (scores held, not in the distribution)</h2><ul>")
        parts += [
            f"<li>{e(x['student'])} ({e(x['id'])}): {e('; '.join(x['why']))}</li>"
            for x in data["integrity"]
        ]
        parts.append("</ul>")
    if data["needs_review"]:
        parts.append("<h2>Waiting for a human look (those criteria held)</h2><ul>")
        parts += [f"<li>{e(n)}</li>" for n in data["needs_review"]]
        parts.append("</ul>")
    parts += _students_html(data, grades)
    return _page("Class summary", "\n".join(parts))


def write(
    grades: list[Grade],
    out: Path,
    levels: dict[str, dict[str, str]] | None = None,
    bank: dict[str, Any] | None = None,
) -> dict[str, Path]:
    """gradebook.csv, grades.json, feedback/*.html, summary.html and summary.json under out."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "feedback").mkdir(exist_ok=True)
    paths = {
        "gradebook": out / "gradebook.csv",
        "summary": out / "summary.html",
        "summary_json": out / "summary.json",
        "grades": out / "grades.json",
    }
    paths["gradebook"].write_text(gradebook_csv(grades, bank), encoding="utf-8")
    names = page_names(grades)
    data = summary_data(grades, names)
    paths["summary_json"].write_text(json.dumps(data, indent=1))
    paths["summary"].write_text(summary_html(data, grades), encoding="utf-8")
    for g, name in zip(grades, names, strict=True):
        (out / "feedback" / name).write_text(feedback_html(g, levels, bank), encoding="utf-8")
    paths["grades"].write_text(
        json.dumps([to_json(g, n) for g, n in zip(grades, names, strict=True)], indent=1)
    )
    return paths


def to_json(g: Grade, page: str = "") -> dict[str, Any]:
    return {
        "source": g.source,
        "student": g.student,
        "exercise": g.exercise,
        "submitted": g.submitted,
        "error": g.error,
        "total": None if g.held else g.total,
        "held": g.held,
        "review": g.review,
        "verify": g.verify,
        "integrity": g.integrity,
        "notes": g.notes,
        "report_id": g.report_id,
        "feedback_page": f"feedback/{page}" if page else "",
        "criteria": [
            {
                "id": c.id,
                "name": c.name,
                "score": c.score,
                "summary": c.summary,
                "evidence": c.evidence,
                "shortcomings": c.shortcomings,
                "override_from": c.override_from,
                "override_reason": c.override_reason,
                "kind": c.kind,
                "review": c.review,
                "held": c.held,
                "done_well": c.done_well,
                "to_raise": c.to_raise,
            }
            for c in g.criteria
        ],
    }


def from_json(data: dict[str, Any]) -> Grade:
    """A grade stored as to_json wrote it, back as a Grade (held criteria stay held)."""
    from grading.checks import Criterion

    return Grade(
        source=data.get("source", ""),
        student=data.get("student") or {},
        exercise=data.get("exercise", ""),
        criteria=[
            Criterion(
                id=c["id"],
                name=c["name"],
                score=c["score"],
                summary=c.get("summary", ""),
                evidence=c.get("evidence", []),
                shortcomings=c.get("shortcomings", []),
                review=c.get("review", []),
                kind=c.get("kind", ""),
                override_from=c.get("override_from"),
                override_reason=c.get("override_reason", ""),
                done_well=c.get("done_well", []),
                to_raise=c.get("to_raise", []),
            )
            for c in data.get("criteria") or []
        ],
        review=data.get("review", []),
        verify=data.get("verify", []),
        integrity=data.get("integrity", []),
        error=data.get("error"),
        submitted=data.get("submitted", ""),
        notes=data.get("notes", []),
        report_id=data.get("report_id", "") or data.get("report", ""),
    )


def levels_of(criteria: list[dict[str, Any]]) -> dict[str, dict[str, str]]:
    return {c["id"]: c.get("levels", {}) for c in criteria}
