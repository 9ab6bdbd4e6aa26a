"""What a benchmark ran on: the CPU's model, its vector extensions and the engine's build target.

Every result file under bench/results/ names this line, so that numbers from different hosts
(AVX-512 on some, AVX2 only on others) are never compared unknowingly.
"""

from __future__ import annotations

import os
import platform
import re
import subprocess
from dataclasses import dataclass
from pathlib import Path

from common import SEDSIM

# the vector extensions that decide how fast the force loop runs, in the order they appeared
VECTOR_FLAGS = ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512dq", "avx512vl", "asimd", "sve")


def cpu_model() -> str:
    """The model name, with the x86 family and model numbers (a virtual machine may show a bare
    "AMD EPYC": family 25 model 1 is Zen 3, family 25 model 17 Zen 4)."""
    try:
        fields: dict[str, str] = {}
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            fields.setdefault(key.strip(), value.strip())
    except OSError:
        return platform.processor() or "unknown CPU"
    name = fields.get("model name") or fields.get("Model") or platform.processor() or "unknown CPU"
    if "cpu family" in fields and "model" in fields:
        name += f" (family {fields['cpu family']}, model {fields['model']})"
    return name


def vector_extensions() -> list[str]:
    """The host's vector extensions among VECTOR_FLAGS, from /proc/cpuinfo's flags."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return []
    match = re.search(r"^(?:flags|Features)\s*:\s*(.*)$", text, re.MULTILINE)
    flags = set(match.group(1).split()) if match else set()
    return [f for f in VECTOR_FLAGS if f in flags]


@dataclass
class EngineKernels:
    """The engine's kernel variants, from `sedsim --version`."""

    built: str  # as the engine lists them: "generic, x86-64-v3, x86-64-v4 (not on this CPU)"
    runs_here: list[str]  # the names of those this CPU runs
    chosen: str  # the one a run picks here (SEDSIM_KERNELS unset)
    generic_target: str  # what the generic ones are built for: "x86-64-v2" by default

    def target_of(self, variant: str) -> str:
        """The instruction set a variant is built for (the generic's is the build's)."""
        return self.generic_target if variant == "generic" else variant


def engine_kernels() -> EngineKernels | None:
    """The engine's kernel variants, or None when it is not built or names none."""
    try:
        done = subprocess.run(
            [str(SEDSIM), "--version"], capture_output=True, text=True, timeout=60
        )
    except OSError:
        return None
    lines = done.stdout.splitlines()
    line = next((x for x in lines if x.startswith("kernels: ")), "")
    if not line:
        return None
    built, _, chosen = line.removeprefix("kernels: ").partition("; this run would use ")
    runs_here = [v for v in built.split(", ") if "not on this CPU" not in v]
    generic = next((x for x in lines if x.startswith("generic kernels: ")), "")
    return EngineKernels(
        built, runs_here, chosen, generic.removeprefix("generic kernels: ") or "unknown"
    )


def engine_target() -> str:
    """The engine's build: its kernel variants and the one it runs here (`sedsim --version`)."""
    if not SEDSIM.exists():
        return "an engine not built yet"
    kernels = engine_kernels()
    if kernels is None:
        return "an engine that names no kernels"
    return (
        f"the engine's kernels {kernels.built} (generic: {kernels.generic_target}), "
        f"running {kernels.chosen}"
    )


def machine_line() -> str:
    ext = ", ".join(vector_extensions()) or "none found"
    return (
        f"{cpu_model()} ({ext}), {os.cpu_count()} cores, "
        f"{platform.system()} {platform.release()}, {engine_target()}"
    )
