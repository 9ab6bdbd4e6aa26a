"""Writes a run folder's files as a digest that two builds can be compared by (bit_identity.sh).

particles.h5: every dataset's shape, type and raw bytes (as SHA-256) and every attribute;
timing.json: everything but the clock readings; every other file as it is.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import sys
from pathlib import Path

import h5py
import numpy as np

CLOCK_KEYS = ("_seconds", "particle_steps_per_second", "ns_per_particle_step")


def dump_h5(path: Path, out: Path) -> None:
    lines: list[str] = []

    def attrs(name: str, obj: h5py.HLObject) -> None:
        for key in sorted(obj.attrs):
            value = obj.attrs[key]
            if isinstance(value, np.ndarray):
                value = value.tolist()
            if isinstance(value, bytes):
                value = value.decode()
            if key == "timing" or "wall" in key:
                value = "<clock>"
            lines.append(f"attr {name}@{key} = {value!r}")

    def visit(name: str, obj: h5py.HLObject) -> None:
        attrs(name, obj)
        if isinstance(obj, h5py.Dataset):
            data = obj[()]
            raw = (
                np.ascontiguousarray(data).tobytes()
                if isinstance(data, np.ndarray)
                else repr(data).encode()
            )
            digest = hashlib.sha256(raw).hexdigest()
            lines.append(f"dataset {name} {obj.shape} {obj.dtype} {digest}")

    with h5py.File(path, "r") as f:
        attrs("/", f)
        f.visititems(visit)
    out.write_text("\n".join(lines) + "\n")


def strip_clock(value: object, physics: bool = False) -> object:
    """The value with every clock reading replaced (the stability block's times are physics)."""
    if isinstance(value, dict):
        return {
            k: "<clock>"
            if not physics and k.endswith(CLOCK_KEYS)
            else strip_clock(v, physics or k == "stability")
            for k, v in value.items()
        }
    if isinstance(value, list):
        return [strip_clock(v, physics) for v in value]
    return value


def main() -> None:
    run, out = Path(sys.argv[1]), Path(sys.argv[2])
    for f in sorted(run.rglob("*")):
        if not f.is_file():
            continue
        rel = str(f.relative_to(run)).replace("/", "__")
        if f.suffix == ".h5":
            dump_h5(f, out / f"{rel}.txt")
        elif f.name == "timing.json":
            text = json.dumps(strip_clock(json.loads(f.read_text())), indent=1, sort_keys=True)
            (out / rel).write_text(text + "\n")
        else:
            shutil.copyfile(f, out / rel)


if __name__ == "__main__":
    main()
