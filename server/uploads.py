"""Each caller's upload area for profile tables: var/uploads/<course>/<login>/<name>.csv.

A scene names a table only by such a name; the service reads the caller's own file and hands the
engine its numbers inline, so the engine never opens a path a request chose. Each table's row
count is kept in the lab's SQLite file when it is saved, so a listing starts no engine.
"""

from __future__ import annotations

import copy
import os
import re
from pathlib import Path
from typing import Any

from sedlab.engine import SEDSIM
from sedlab.profiles import ProfileError, read_profile
from server.accounts import Identity
from server.models import FieldError
from server.store import Store

NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]{0,59}\.csv$")
NAME_RULE = "a file name ending in .csv: 1 to 64 letters, digits and . _ - , no '/'"

SCHEMA = """
CREATE TABLE IF NOT EXISTS uploads (
    path TEXT PRIMARY KEY, rows INTEGER NOT NULL, bytes INTEGER NOT NULL, mtime REAL NOT NULL
);
"""


class UploadRefused(ValueError):
    """Not stored; the text names the field, the value and what is allowed."""


class Uploads:
    def __init__(
        self, root: Path, store: Store, max_bytes: int, max_files: int, sedsim: Path = SEDSIM
    ) -> None:
        self.root = root.resolve()
        self.store = store  # its file keeps each table's row count (the uploads table)
        self.sedsim = sedsim  # the engine reads every table (sedlab/profiles.py)
        self.max_bytes = max_bytes
        self.max_files = max_files

    def area(self, who: Identity) -> Path:
        path = (self.root / who.course / who.login).resolve()
        if not path.is_relative_to(self.root) or path == self.root:
            raise UploadRefused(f"no upload area for {who.owner!r}")
        path.mkdir(parents=True, exist_ok=True, mode=0o700)
        return path

    def _file(self, who: Identity, name: str) -> Path:
        if not NAME.match(name):
            raise UploadRefused(f"name: {name!r} is not allowed; allowed: {NAME_RULE}")
        return self.area(who) / name

    def save(self, who: Identity, name: str, data: bytes) -> dict[str, Any]:
        target = self._file(who, name)
        if len(data) > self.max_bytes:
            raise UploadRefused(
                f"file: {len(data)} bytes; allowed up to {self.max_bytes} bytes per table"
            )
        if not target.exists() and len(self.list(who)) >= self.max_files:
            raise UploadRefused(
                f"name: you already have {self.max_files} uploads (the most allowed); "
                "delete one first"
            )
        try:
            data.decode("utf-8")
        except UnicodeDecodeError as e:
            raise UploadRefused(f"file: {name!r} is not UTF-8 text ({e})") from e
        partial = target.with_name(f".{name}.part")
        fd = os.open(partial, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_NOFOLLOW, 0o600)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        try:
            rows = read_profile(partial, self.sedsim)
        except (ProfileError, ValueError, KeyError) as e:
            partial.unlink()
            raise UploadRefused(
                f"file: {name!r} is not a velocity profile table (columns z in m and u in "
                f"m/s): {str(e).replace(partial.name, name)}"
            ) from e
        partial.replace(target)
        return self._entry(target, {}, len(rows))

    def _key(self, path: Path) -> str:
        return path.relative_to(self.root).as_posix()

    def _entry(
        self, path: Path, counted: dict[str, Any], rows: int | None = None
    ) -> dict[str, Any]:
        """The table's listing; its row count as kept at save time (`counted`, by key), or,
        for a table an older lab saved or one changed on disk since, counted now and kept."""
        st = path.stat()
        key = self._key(path)
        kept = counted.get(key)
        if rows is None and kept and (kept["bytes"], kept["mtime"]) == (st.st_size, st.st_mtime):
            rows = kept["rows"]
        if rows is None or kept is None or kept["rows"] != rows:
            rows = len(read_profile(path, self.sedsim)) if rows is None else rows
            with self.store.db() as db:
                db.execute(
                    "INSERT OR REPLACE INTO uploads (path, rows, bytes, mtime) VALUES (?, ?, ?, ?)",
                    (key, rows, st.st_size, st.st_mtime),
                )
        return {"name": path.name, "bytes": st.st_size, "rows": rows, "created": st.st_mtime}

    def list(self, who: Identity) -> list[dict[str, Any]]:
        area = self.area(who)
        prefix = self._key(area) + "/"
        with self.store.db() as db:
            counted = {
                r["path"]: dict(r)
                for r in db.execute(
                    "SELECT * FROM uploads WHERE substr(path, 1, ?) = ?", (len(prefix), prefix)
                )
            }
        return [self._entry(p, counted) for p in sorted(area.iterdir()) if NAME.match(p.name)]

    def path(self, who: Identity, name: str) -> Path | None:
        path = self._file(who, name)
        return path if path.is_file() and not path.is_symlink() else None

    def delete(self, who: Identity, name: str) -> bool:
        path = self.path(who, name)
        if path is None:
            return False
        path.unlink()
        with self.store.db() as db:
            db.execute("DELETE FROM uploads WHERE path = ?", (self._key(path),))
        return True

    def resolve(
        self, who: Identity, scene: dict[str, Any]
    ) -> tuple[dict[str, Any], list[FieldError]]:
        """The scene with a table named by upload replaced by its rows, or why it cannot be."""
        fluid = scene.get("fluid") if isinstance(scene, dict) else None
        table = fluid.get("table") if isinstance(fluid, dict) else None
        if not isinstance(table, str):
            return scene, []
        mine = ", ".join(e["name"] for e in self.list(who)) or "none yet"
        if not NAME.match(table):
            return scene, [
                FieldError(
                    field="fluid.table",
                    message=f"{table!r}: a table is named by one of your uploads (POST "
                    f"/api/uploads), never by a path; allowed: {NAME_RULE}; yours: {mine}",
                )
            ]
        path = self.path(who, table)
        if path is None:
            return scene, [
                FieldError(
                    field="fluid.table",
                    message=f"{table!r} is not one of your uploads; upload it with POST "
                    f"/api/uploads (yours: {mine})",
                )
            ]
        out = copy.deepcopy(scene)
        out["fluid"]["table"] = read_profile(path, self.sedsim)
        return out, []
