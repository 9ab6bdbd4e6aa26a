"""What the bench scripts share: the repository's folders, the engine as sedlab/engine.py
knows it (binary, MPI environment, exit codes) and `render`, which fills a report's markdown
template. A script imports it as `from common import ...` after putting bench/ on sys.path (it
runs as `python bench/NAME.py`)."""

from __future__ import annotations

import sys
from collections.abc import Iterable
from pathlib import Path
from string import Template

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "results"
TEMPLATES = ROOT / "bench" / "templates"
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from sedlab.engine import MPI_ROOT_ENV, SEDSIM, Exit, mpi_env  # noqa: E402

__all__ = [
    "ROOT",
    "RESULTS",
    "SEDSIM",
    "MPI_ROOT_ENV",
    "Exit",
    "mpi_env",
    "render",
    "line_block",
    "TEMPLATES",
]


def render(name: str, **fields: object) -> str:
    """bench/templates/NAME.md with each $field replaced by str(value) (string.Template; `$$` is
    a dollar sign). A field the template names and the call does not give, or one the call gives
    and the template does not name, is an error: a report never goes out half filled."""
    template = Template((TEMPLATES / f"{name}.md").read_text(encoding="utf-8"))
    named = set(template.get_identifiers())
    if missing := named - fields.keys():
        raise KeyError(f"{name}.md: no value for {sorted(missing)}")
    if unused := fields.keys() - named:
        raise KeyError(f"{name}.md: no place for {sorted(unused)}")
    return template.substitute(fields)


def line_block(lines: Iterable[str]) -> str:
    """Lines for a field that starts a template line: each ends in a newline, and no lines
    leave nothing (not an empty line)."""
    return "".join(f"{line}\n" for line in lines)
