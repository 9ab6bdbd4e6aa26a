"""The bench reports come from bench/templates/ through bench/common.py's render: every template
is filled (no `$field` left), and a report rendered from a committed result's data is the
committed report, byte for byte, where the data holds all the report says."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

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
        rows = [
            {k: float(v) if "." in v else int(v) for k, v in r.items()} for r in csv.DictReader(f)
        ]
    scene = {
        "forces": {"lift_coefficient": 0.2},
        "bed": {"restitution": 0.65, "friction": 0.3, "rolling_friction": 0.05, "size_spread": 0.2},
        "fluid": {"roughness": 0.00125},
        "time": {"dt": 2e-5},
    }
    sensitivity = [
        (name, salt.Hops(2.0, 0.03, 10.0, 100 + n, 1.0, 9.0, 6.0, 0.9, 0.4, 3))
        for n, (name, _) in enumerate(salt.SENSITIVITY)
    ]
    text = salt.markdown(rows, scene, sensitivity)
    committed = (RESULTS / "saltation.md").read_text().splitlines()
    table = [line for line in text.splitlines() if line.startswith("| T*") or "| 1.0 |" in line]
    assert table and all(line in committed for line in table)
    return text


REPORTS = {"output_speed": output_speed, "pile": pile, "presets": presets, "saltation": saltation}


def test_every_template_has_a_report_here() -> None:
    assert {p.stem for p in TEMPLATES.glob("*.md")} == set(REPORTS)


@pytest.mark.parametrize("name", sorted(REPORTS))
def test_the_report_is_filled_from_its_template(name: str) -> None:
    filled(REPORTS[name]())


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
