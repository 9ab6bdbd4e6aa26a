"""Velocity profiles u(z) as tables: read and check a CSV such as OpenFOAM's line sampling writes.

The engine's `fluid.profile=table` (pending, see exercises/10-velocity-profiles.json) will read the
same layout. Here the table is checked before it goes anywhere: at least two rows, finite numbers,
heights at or above the bed and strictly increasing, speeds within the engine's |U| <= 20 m/s.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

U_COLUMNS = ("u", "U_0", "Ux", "U:0")  # ours, OpenFOAM's csv set output, common exports
MAX_SPEED = 20.0  # m/s, the engine's limit on fluid.velocity


class ProfileError(ValueError):
    """The table cannot be a velocity profile; the text says where and why."""


def read_profile(path: Path, z_column: str = "z", u_column: str | None = None) -> list[list[float]]:
    """[[z, u], ...] in metres and metres per second, checked."""
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        header = [h.strip() for h in reader.fieldnames or []]
        if z_column not in header:
            raise ProfileError(f"{path.name}: no column {z_column!r}; columns are {header}")
        u_col = u_column or next((c for c in U_COLUMNS if c in header), None)
        if u_col is None or u_col not in header:
            raise ProfileError(f"{path.name}: no speed column (tried {u_column or U_COLUMNS})")
        rows = []
        for line, row in enumerate(reader, start=2):
            row = {k.strip(): v for k, v in row.items() if k is not None}
            try:
                rows.append([float(row[z_column]), float(row[u_col])])
            except (TypeError, ValueError) as e:
                raise ProfileError(f"{path.name} line {line}: not a number ({e})") from e
    check_profile(rows, path.name)
    return rows


def check_profile(rows: list[list[float]], name: str = "table") -> None:
    if len(rows) < 2:
        raise ProfileError(f"{name}: {len(rows)} row(s); a profile needs at least 2")
    for k, (z, u) in enumerate(rows):
        if not (math.isfinite(z) and math.isfinite(u)):
            raise ProfileError(f"{name} row {k + 1}: z = {z}, u = {u} is not finite")
        if z < 0:
            raise ProfileError(f"{name} row {k + 1}: z = {z} m lies below the bed (z >= 0)")
        if abs(u) > MAX_SPEED:
            raise ProfileError(f"{name} row {k + 1}: u = {u} m/s; allowed -20 to 20 m/s")
        if k and z <= rows[k - 1][0]:
            raise ProfileError(
                f"{name} row {k + 1}: z = {z} m after {rows[k - 1][0]} m; heights must increase"
            )


def interpolate(rows: list[list[float]], z: float) -> float:
    """u at height z: linear between rows, zero at the bed below the first row (no slip) and the
    last row's value above the table (as the engine holds profiles above the depth)."""
    z0, u0 = rows[0]
    if z <= z0:
        return u0 * max(z, 0.0) / z0 if z0 > 0 else u0
    for (za, ua), (zb, ub) in zip(rows, rows[1:], strict=False):
        if z <= zb:
            return ua + (ub - ua) * (z - za) / (zb - za)
    return rows[-1][1]
