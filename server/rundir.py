"""The one folder each run owns, and the names inside it. No request path is joined here."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class RunDir:
    root: Path

    @classmethod
    def of(cls, runs_dir: Path, run_id: str) -> RunDir:
        return cls(runs_dir.resolve() / run_id)

    @property
    def scene(self) -> Path:
        return self.root / "scene.json"

    @property
    def stderr(self) -> Path:
        return self.root / "engine.err"

    @property
    def out(self) -> Path:
        """The engine's OUTDIR: particles.h5, timing.json, csv/."""
        return self.root / "out"

    @property
    def h5(self) -> Path:
        return self.out / "particles.h5"

    @property
    def timing(self) -> Path:
        return self.out / "timing.json"

    @property
    def csv(self) -> Path:
        return self.out / "csv"

    @property
    def exports(self) -> Path:
        """Downloads made from the engine's files, made once and kept."""
        return self.root / "exports"
