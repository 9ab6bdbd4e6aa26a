"""What a figure says about itself: title, axis labels, units and caption.

Lab figures carry these as data. A student's own SVG is read for its text (matplotlib's layout,
elements named title/xlabel/ylabel, or else the layout of the text: rotated text is the y label,
the top line the title, the lowest line under the tick numbers the x label). A PNG is read
from its metadata file. A figure whose text cannot be read is marked for a human look.
"""

from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from typing import Any

from grading.bundle import Bundle

UNIT = re.compile(
    r"\(([^()]*)\)\s*$|\[([^\[\]]*)\]\s*$|\s/\s*\S+\s*$|\bin\s+[A-Za-z\u00b5][\w/^.*\u00b7-]*\s*$"
)
NUMBER = re.compile(r"^[\s\u2212+\-\d.,eE×^%10⁰¹²³⁴⁵⁶⁷⁸⁹⁻]*$")


@dataclass
class FigureText:
    id: str
    kind: str
    series: str | None
    readable: bool = True
    why_unreadable: str = ""
    title: str = ""
    x_label: str = ""
    y_label: str = ""
    x_unit: str = ""
    y_unit: str = ""
    caption: str = ""
    runs: list[str] = field(default_factory=list)


def unit_of(label: str) -> str:
    """The unit written in an axis label: 'height z (m)', 'speed [m/s]', 'x / m', 'x in mm'."""
    m = UNIT.search(label.strip())
    if not m:
        return ""
    text = next((g for g in m.groups() if g is not None), m.group(0))
    return text.strip().lstrip("/").strip().removeprefix("in ").strip() or "-"


def read(fig: dict[str, Any], bundle: Bundle) -> FigureText:
    out = FigureText(id=fig["id"], kind=fig["kind"], series=fig.get("series"))
    out.caption = (fig.get("caption") or "").strip()
    if fig["kind"] == "lab":
        x, y = fig.get("x") or {}, fig.get("y") or {}
        out.title = (fig.get("title") or "").strip()
        out.x_label, out.y_label = (x.get("label") or "").strip(), (y.get("label") or "").strip()
        out.x_unit = (x.get("unit") or "").strip() or unit_of(out.x_label)
        out.y_unit = (y.get("unit") or "").strip() or unit_of(out.y_label)
        out.runs = [line["run"] for line in fig.get("lines", [])]
        return out
    data = bundle.file(fig["file"]) or b""
    if fig["kind"] == "svg":
        _read_svg(out, data)
    else:
        _read_png(out, fig, bundle, data)
    return out


def _read_png(out: FigureText, fig: dict[str, Any], bundle: Bundle, data: bytes) -> None:
    if not data.startswith(b"\x89PNG\r\n\x1a\n"):
        out.readable, out.why_unreadable = False, "the file is not a PNG image"
        return
    if not fig.get("meta"):
        out.readable = False
        out.why_unreadable = "a PNG without a metadata file: its title and labels cannot be read"
        return
    try:
        meta = json.loads((bundle.file(fig["meta"]) or b"").decode("utf-8"))
        if not isinstance(meta, dict):
            raise ValueError("not a JSON object")
    except (ValueError, UnicodeDecodeError) as e:
        out.readable, out.why_unreadable = False, f"its metadata file cannot be read ({e})"
        return
    text = {
        k: meta.get(k) if isinstance(meta.get(k), str) else ""
        for k in ("title", "x_label", "y_label", "x_unit", "y_unit", "caption")
    }
    out.title, out.x_label, out.y_label = text["title"], text["x_label"], text["y_label"]
    out.x_unit = text["x_unit"] or unit_of(out.x_label)
    out.y_unit = text["y_unit"] or unit_of(out.y_label)
    out.caption = out.caption or text["caption"].strip()


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _text_of(el: ET.Element) -> str:
    """Visible text of a <text> element."""
    if _local(str(el.tag)) == "text":
        return " ".join("".join(el.itertext()).split())
    return ""


def _read_svg(out: FigureText, data: bytes) -> None:
    if b"<!ENTITY" in data[:4096]:
        out.readable, out.why_unreadable = False, "the SVG declares entities; it is not read"
        return
    try:
        parser = ET.XMLParser(target=_CommentKeeper())
        parser.feed(data)
        root = parser.close()
    except ET.ParseError as e:
        out.readable, out.why_unreadable = False, f"the SVG is not well-formed XML ({e})"
        return
    if root is None or _local(root.tag) != "svg":
        out.readable, out.why_unreadable = False, "the file is not an SVG image"
        return
    if not _by_structure(out, root):
        texts = _svg_texts(root)
        if not any(t for t, *_ in texts):
            out.readable = False
            out.why_unreadable = "the SVG holds no readable text (text drawn as outlines?)"
            return
        _by_layout(out, texts)
    out.x_unit, out.y_unit = unit_of(out.x_label), unit_of(out.y_label)


class _CommentKeeper(ET.TreeBuilder):
    """Keeps comments as elements: matplotlib writes the text it draws as outlines in them."""

    def __init__(self) -> None:
        super().__init__(insert_comments=True)


def _group_text(el: ET.Element) -> str:
    parts = []
    for node in el.iter():
        if node.tag is ET.Comment:
            parts.append((node.text or "").strip())
        elif _local(str(node.tag)) == "text":
            parts.append(_text_of(node))
    return " ".join(p for p in parts if p)


def _by_structure(out: FigureText, root: ET.Element) -> bool:
    """matplotlib's SVG: axes in <g id="axes_N">, axis labels last in <g id="matplotlib.axis_N">,
    the title a text group of the axes itself; or elements whose id or class says what they are."""
    named: dict[str, str] = {}
    for el in root.iter():
        if el.tag is ET.Comment:
            continue
        tag = f"{el.get('id', '')} {el.get('class', '')}".lower()
        for key, words in (
            ("title", ("title",)),
            ("x", ("xlabel", "x-label", "x_label")),
            ("y", ("ylabel", "y-label", "y_label")),
        ):
            if key not in named and any(w in tag.split() or tag.startswith(w) for w in words):
                if text := _group_text(el):
                    named[key] = text
    axes = [
        el
        for el in root.iter()
        if el.tag is not ET.Comment and (el.get("id") or "").startswith("axes_")
    ]
    if axes:
        ax = axes[0]
        for child in ax:
            cid = child.get("id") or "" if child.tag is not ET.Comment else ""
            if cid.startswith("matplotlib.axis_"):
                groups = [
                    g
                    for g in child
                    if g.tag is not ET.Comment and (g.get("id") or "").startswith("text_")
                ]
                if groups:
                    which = "x" if cid.endswith("_1") else "y"
                    named.setdefault(which, _group_text(groups[-1]))
            elif cid.startswith("text_") and "title" not in named:
                named["title"] = _group_text(child)
    if not named:
        title = next(
            (el for el in root if el.tag is not ET.Comment and _local(el.tag) == "title"), None
        )
        if title is None:
            return False
        named["title"] = " ".join("".join(title.itertext()).split())
    out.title = named.get("title", "")
    out.x_label = named.get("x", "")
    out.y_label = named.get("y", "")
    return bool(axes) or bool(out.x_label or out.y_label)


def _svg_texts(root: ET.Element) -> list[tuple[str, float, float, bool]]:
    """(text, x, y, rotated) of every <text> element."""
    out = []
    for el in root.iter():
        if el.tag is ET.Comment or _local(str(el.tag)) != "text":
            continue
        transform = el.get("transform", "")
        rotated = bool(re.search(r"rotate\(\s*-?(90|270)", transform))
        x, y = _number(el.get("x")), _number(el.get("y"))
        m = re.search(r"translate\(\s*([-\d.eE]+)[ ,]+([-\d.eE]+)", transform)
        if m:
            x, y = x + float(m.group(1)), y + float(m.group(2))
        out.append((_text_of(el), x, y, rotated))
    return out


def _number(value: str | None) -> float:
    try:
        return float((value or "0").split()[0].rstrip("px"))
    except ValueError:
        return 0.0


def _by_layout(out: FigureText, texts: list[tuple[str, float, float, bool]]) -> None:
    words = [(t, x, y, r) for t, x, y, r in texts if t and not NUMBER.match(t)]
    numbers = [(t, x, y) for t, x, y, _ in texts if t and NUMBER.match(t)]
    rotated = [w for w in words if w[3]]
    flat = [w for w in words if not w[3]]
    if rotated and not out.y_label:
        out.y_label = rotated[0][0]
    if not flat:
        return
    top = min(flat, key=lambda w: w[2])
    lowest_tick = max((y for _, _, y in numbers), default=None)
    below = [w for w in flat if lowest_tick is not None and w[2] > lowest_tick and w is not top]
    if below and not out.x_label:
        out.x_label = min(below, key=lambda w: w[2])[0]
    if not out.title and (top is not (below[0] if below else None)):
        out.title = top[0]
