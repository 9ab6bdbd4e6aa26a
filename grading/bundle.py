"""Report bundles: reading them safely from folders, zips and LMS downloads, and writing them.

A bundle is `report.json` (layout in report.schema.json, explained in README.md) plus the figure
files it names, under `figures/`. Nothing of a bundle is ever written to disk while it is read:
zips are read into memory with limits on every entry, so a path that climbs out of its folder,
a link or a huge file is refused with a reason instead of followed.
"""

from __future__ import annotations

import io
import json
import posixpath
import stat
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import jsonschema
import jsonschema_rs

REPORT = "report.json"
SCHEMA_FILE = Path(__file__).with_name("report.schema.json")


@dataclass(frozen=True)
class Limits:
    report_bytes: int = 4 * 1024 * 1024  # report.json
    file_bytes: int = 5 * 1024 * 1024  # any other file
    total_bytes: int = 20 * 1024 * 1024  # one bundle, uncompressed
    files: int = 200  # entries of one bundle
    nested_zip_bytes: int = 50 * 1024 * 1024  # a bundle zip inside an LMS download zip
    depth: int = 4  # zips inside zips, or folders inside folders, below one input
    batch_bytes: int = 1024 * 1024 * 1024  # everything one batch inflates and reads
    batch_entries: int = 50_000  # zip entries and folder entries one batch looks at


LIMITS = Limits()


class Budget:
    """What one batch may still read: the limits summed over all its inputs, so that many small
    zips cannot add up to a bomb."""

    def __init__(self, limits: Limits) -> None:
        self.limits = limits
        self.bytes = 0
        self.entries = 0

    def take(self, entries: int = 0, nbytes: int = 0) -> None:
        self.entries += entries
        self.bytes += nbytes
        if self.entries > self.limits.batch_entries:
            raise BundleError(
                f"the batch holds more than {self.limits.batch_entries:,} entries; "
                "split it into smaller batches"
            )
        if self.bytes > self.limits.batch_bytes:
            raise BundleError(
                f"the batch inflates past {self.limits.batch_bytes:,} bytes; "
                "split it into smaller batches"
            )


class BundleError(Exception):
    """A bundle that cannot be read; the text says why, for the instructor and the student."""


@dataclass
class Bundle:
    report: dict[str, Any]
    files: dict[str, bytes] = field(default_factory=dict)
    source: str = ""

    @property
    def student(self) -> dict[str, Any]:
        return self.report["student"]

    def file(self, name: str) -> bytes | None:
        return self.files.get(_clean(name)) if _safe(name) else None


@dataclass
class Item:
    """One submission found in the inputs: a bundle, or why there is none."""

    source: str
    bundle: Bundle | None = None
    error: str | None = None


@cache
def schema() -> dict[str, Any]:
    return json.loads(SCHEMA_FILE.read_text())


@cache
def _validators() -> tuple[jsonschema_rs.Draft202012Validator, jsonschema.Draft202012Validator]:
    """The format's schema compiled twice: jsonschema-rs answers "valid?" fast (a class's
    reports are nearly all valid), jsonschema words the errors of the few that are not."""
    return jsonschema_rs.Draft202012Validator(schema()), jsonschema.Draft202012Validator(schema())


def validate(report: Any) -> None:
    """Raise BundleError naming the first place where report.json breaks the format."""
    if not isinstance(report, dict):
        raise BundleError("report.json does not hold a JSON object")
    fast, worded = _validators()
    errors = (
        []
        if fast.is_valid(report)
        else sorted(worded.iter_errors(report), key=lambda e: list(e.absolute_path))
    )
    if errors:
        e = errors[0]
        where = "/".join(str(p) for p in e.absolute_path) or "the top level"
        more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        raise BundleError(f"report.json breaks the bundle format at {where}: {e.message}{more}")
    ids = [s["id"] for s in report["series"]]
    if len(set(ids)) != len(ids):
        raise BundleError("report.json: two series share one id")
    figs = [f["id"] for f in report["figures"]]
    if len(set(figs)) != len(figs):
        raise BundleError("report.json: two figures share one id")


def _safe(name: str) -> bool:
    """A relative path that stays inside its folder."""
    if not name or "\\" in name or "\x00" in name or name.startswith("/"):
        return False
    if len(name) > 1 and name[1] == ":":  # a Windows drive
        return False
    parts = [p for p in name.split("/") if p not in ("", ".")]
    return bool(parts) and ".." not in parts


def _clean(name: str) -> str:
    return posixpath.normpath(name)


def parse(files: dict[str, bytes], source: str, limits: Limits = LIMITS) -> Bundle:
    """A bundle from its files (paths relative to the bundle's root)."""
    raw = files.get(REPORT)
    if raw is None:
        raise BundleError(f"no {REPORT} at the top of the bundle")
    try:
        report = json.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as e:
        raise BundleError(f"{REPORT} is not UTF-8 text: {e.reason} at byte {e.start}") from e
    except json.JSONDecodeError as e:
        raise BundleError(
            f"{REPORT} is not valid JSON: {e.msg} (line {e.lineno}, column {e.colno})"
        ) from e
    validate(report)
    bundle = Bundle(report=report, files=files, source=source)
    for fig in report["figures"]:
        for key in ("file", "meta"):
            name = fig.get(key)
            if name is None:
                continue
            if not _safe(name):
                raise BundleError(f"figure {fig['id']}: {key} {name!r} leaves the bundle's folder")
            if _clean(name) not in files:
                raise BundleError(f"figure {fig['id']}: {key} {name!r} is missing from the bundle")
    return bundle


def _check_sizes(sizes: dict[str, int], source: str, limits: Limits) -> None:
    if len(sizes) > limits.files:
        raise BundleError(f"{len(sizes)} files; a bundle holds at most {limits.files}")
    for name, size in sizes.items():
        cap = limits.report_bytes if name == REPORT else limits.file_bytes
        if size > cap:
            raise BundleError(f"{name} is {size:,} bytes; the limit for it is {cap:,}")
    total = sum(sizes.values())
    if total > limits.total_bytes:
        raise BundleError(f"the bundle holds {total:,} bytes; the limit is {limits.total_bytes:,}")


def _read_capped(zf: zipfile.ZipFile, info: zipfile.ZipInfo, cap: int) -> bytes:
    """An entry's bytes, refusing one that inflates past `cap` whatever its header says."""
    with zf.open(info) as f:
        data = f.read(cap + 1)
    if len(data) > cap:
        raise BundleError(f"{info.filename} inflates past {cap:,} bytes")
    return data


def _zip_members(zf: zipfile.ZipFile) -> list[zipfile.ZipInfo]:
    out = []
    for info in zf.infolist():
        name = info.filename
        if not _safe(name):
            raise BundleError(f"the zip holds the path {name!r}, which climbs out of its folder")
        mode = info.external_attr >> 16
        if stat.S_ISLNK(mode):
            raise BundleError(f"the zip holds a link ({name}); bundles hold plain files only")
        if not info.is_dir():
            out.append(info)
    return out


def _root_prefix(names: list[str]) -> str | None:
    """'' when report.json is at the top, 'dir/' when everything sits in one folder with it."""
    if REPORT in names:
        return ""
    tops = {n.split("/", 1)[0] for n in names}
    if len(tops) == 1 and f"{next(iter(tops))}/{REPORT}" in names:
        return next(iter(tops)) + "/"
    return None


def read_zip(
    data: bytes | Path,
    source: str,
    limits: Limits = LIMITS,
    depth: int = 0,
    budget: Budget | None = None,
) -> Iterator[Item]:
    """The bundles in a zip: one, or each zip or folder inside an LMS download. `depth` counts
    the zips this one sits in; `budget` is what the batch may still read."""
    budget = budget or Budget(limits)
    if depth > limits.depth:
        yield Item(
            source, error=f"zips nested more than {limits.depth} deep; bundles are not nested"
        )
        return
    try:
        zf = zipfile.ZipFile(data if isinstance(data, Path) else io.BytesIO(data))
    except (zipfile.BadZipFile, OSError) as e:
        yield Item(source, error=f"not a readable zip file ({e})")
        return
    with zf:
        try:
            members = _zip_members(zf)
            budget.take(entries=len(zf.infolist()))
        except BundleError as e:
            yield Item(source, error=str(e))
            return
        names = [m.filename for m in members]
        prefix = _root_prefix(names)
        if prefix is not None:
            yield _item(
                lambda: _bundle_from_zip(zf, members, prefix, source, limits, budget), source
            )
            return
        # an LMS download: bundles as zips, or as folders holding report.json
        folders = sorted({posixpath.dirname(n) for n in names if posixpath.basename(n) == REPORT})
        found = False
        for folder in folders:
            inner = [m for m in members if m.filename.startswith(folder + "/")]
            found = True
            yield _item(
                lambda inner=inner, folder=folder: _bundle_from_zip(
                    zf, inner, folder + "/", f"{source}:{folder}", limits, budget
                ),
                f"{source}:{folder}",
            )
        for m in members:
            if m.filename.lower().endswith(".zip"):
                found = True
                where = f"{source}:{m.filename}"
                if m.file_size > limits.nested_zip_bytes:
                    yield Item(
                        where,
                        error=f"{m.file_size:,} bytes; the limit is {limits.nested_zip_bytes:,}",
                    )
                    continue
                if depth + 1 > limits.depth:
                    yield Item(
                        where,
                        error=f"zips nested more than {limits.depth} deep; bundles are not nested",
                    )
                    continue
                try:
                    inner_bytes = _read_capped(zf, m, limits.nested_zip_bytes)
                    budget.take(nbytes=len(inner_bytes))
                except (BundleError, zipfile.BadZipFile, OSError, EOFError) as e:
                    yield Item(where, error=f"cannot be read: {e}")
                    continue
                yield from read_zip(inner_bytes, where, limits, depth + 1, budget)
        if not found:
            yield Item(source, error=f"no {REPORT} in this zip, and no bundles inside it")


def _item(make: Any, source: str) -> Item:
    try:
        return Item(source, bundle=make())
    except BundleError as e:
        return Item(source, error=str(e))
    except (zipfile.BadZipFile, OSError, EOFError, RuntimeError, NotImplementedError) as e:
        return Item(source, error=f"the zip cannot be read: {e}")


def _bundle_from_zip(
    zf: zipfile.ZipFile,
    members: list[zipfile.ZipInfo],
    prefix: str,
    source: str,
    limits: Limits,
    budget: Budget,
) -> Bundle:
    inner = {m.filename[len(prefix) :]: m for m in members if m.filename.startswith(prefix)}
    _check_sizes({n: m.file_size for n, m in inner.items()}, source, limits)
    files = {}
    for name, info in inner.items():
        cap = limits.report_bytes if name == REPORT else limits.file_bytes
        files[_clean(name)] = _read_capped(zf, info, cap)
        budget.take(nbytes=len(files[_clean(name)]))
    if sum(map(len, files.values())) > limits.total_bytes:
        raise BundleError(f"the bundle inflates past {limits.total_bytes:,} bytes")
    return parse(files, source, limits)


def read_folder(
    folder: Path, source: str | None = None, limits: Limits = LIMITS, budget: Budget | None = None
) -> Bundle:
    """A bundle stored as a folder; links and paths outside it are refused."""
    source = source or str(folder)
    budget = budget or Budget(limits)
    root = folder.resolve()
    sizes: dict[str, int] = {}
    paths: dict[str, Path] = {}
    for path in sorted(folder.rglob("*")):
        rel = path.relative_to(folder).as_posix()
        if path.is_symlink():
            raise BundleError(f"{rel} is a link; bundles hold plain files only")
        if path.is_dir():
            continue
        if not path.is_file() or not path.resolve().is_relative_to(root):
            raise BundleError(f"{rel} is not a plain file inside the bundle")
        sizes[rel] = path.stat().st_size
        paths[rel] = path
        if len(sizes) > limits.files:
            break
    _check_sizes(sizes, source, limits)
    budget.take(entries=len(sizes), nbytes=sum(sizes.values()))
    return parse({rel: p.read_bytes() for rel, p in paths.items()}, source, limits)


def discover(inputs: list[Path], limits: Limits = LIMITS) -> Iterator[Item]:
    """Every submission in the inputs: bundle folders, bundle zips, folders or zips of them.
    A batch shares one budget; whatever an input holds, it yields rows and never raises."""
    budget = Budget(limits)
    for path in inputs:
        try:
            yield from _discover(path, limits, budget, depth=0)
        except BundleError as e:
            yield Item(str(path), error=str(e))
        except (OSError, RecursionError) as e:
            yield Item(str(path), error=f"cannot be read: {e!r}")


def _discover(path: Path, limits: Limits, budget: Budget, depth: int) -> Iterator[Item]:
    source = str(path)
    if depth > limits.depth:
        yield Item(source, error=f"folders nested more than {limits.depth} deep below the input")
    elif path.is_symlink():
        yield Item(source, error="a link; submissions must be plain files or folders")
    elif path.is_dir():
        if (path / REPORT).exists():
            try:
                yield Item(source, bundle=read_folder(path, source, limits, budget))
            except BundleError as e:
                yield Item(source, error=str(e))
            except OSError as e:
                yield Item(source, error=f"cannot be read: {e}")
            return
        children = sorted(path.iterdir())
        budget.take(entries=len(children))
        for child in children:
            if child.name.startswith("."):
                continue
            yield from _discover(child, limits, budget, depth + 1)
        if depth == 0 and not children:
            yield Item(source, error="an empty folder")
    elif path.is_file() and path.suffix.lower() == ".zip":
        size = path.stat().st_size
        if size > limits.nested_zip_bytes:
            yield Item(
                source,
                error=f"{size:,} bytes; a submission zip holds at most {limits.nested_zip_bytes:,}",
            )
            return
        yield from read_zip(path, source, limits, budget=budget)
    elif path.is_file():
        yield Item(
            source, error="not a report bundle (expected a folder with report.json or a .zip)"
        )
    else:
        yield Item(source, error="no such file or folder")


def to_zip(bundle: Bundle) -> bytes:
    """The bundle as zip bytes: report.json first, then its files."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(REPORT, json.dumps(bundle.report, indent=1))
        for name, data in sorted(bundle.files.items()):
            if name != REPORT:
                zf.writestr(name, data)
    return buf.getvalue()


def write_folder(bundle: Bundle, folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / REPORT).write_text(json.dumps(bundle.report, indent=1))
    for name, data in bundle.files.items():
        if name == REPORT or not _safe(name):
            continue
        dest = folder / _clean(name)
        dest.parent.mkdir(parents=True, exist_ok=True)
        dest.write_bytes(data)
