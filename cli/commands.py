"""The `sedlab` command line. Subcommands:

    sedlab sweep [--exercise ID | --scene FILE] [--ranks 1,2,4,8] [--grains 200,400] ...
        a timing sweep: here through the service's own queue and runner (a private var/ under
        the output folder), or through a running service with --server URL --token TOKEN
    sedlab profile FILE
        check a velocity-profile table u(z) as the engine reads it, print it as the scene's
        inline fluid.table

Each subcommand is a function `cmd_<name>(args) -> int`; a later one (`sedlab grade`) adds its
parser in `parser()` and its function beside the others.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from sedlab.scaling import Table


def _ints(text: str) -> list[int]:
    try:
        return [int(x) for x in text.replace(" ", "").split(",") if x]
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"{text!r}: give whole numbers separated by commas") from e


def _words(text: str) -> list[str]:
    return [x for x in text.replace(" ", "").split(",") if x]


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="sedlab", description="sedlab's command line")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("sweep", help="time a scene over rank counts and grain counts")
    start = s.add_mutually_exclusive_group()
    start.add_argument("--exercise", help="start from this exercise's preset and grid")
    start.add_argument("--scene", type=Path, help="a scene JSON file (engine keys)")
    s.add_argument("--ranks", type=_ints, help="rank counts, e.g. 1,2,4,8")
    s.add_argument("--grains", type=_ints, help="grain counts, e.g. 200,400,800,1200")
    s.add_argument("--modes", type=_words, help="parallel modes: replicated, domain or both")
    s.add_argument("--repeats", type=int, help="runs per point (median and spread)")
    s.add_argument("--box", choices=["fixed", "scaled"], help="keep the box, or scale it with N")
    s.add_argument("--set", action="append", default=[], metavar="KEY=JSON",
                   help="override a scene key, e.g. time.duration=0.01")  # fmt: skip
    s.add_argument("--no-oversubscribe", action="store_true", help="refuse ranks above cores")
    s.add_argument("-o", "--out", type=Path, default=Path("sedlab-sweep"), help="output folder")
    s.add_argument("--server", help="URL of a running sedlab service, e.g. http://127.0.0.1:8000")
    s.add_argument("--token", default=os.environ.get("SEDLAB_TOKEN"), help="bearer token")
    s.add_argument("--cores", type=int, help="cores the local runner may use (default: all)")
    s.set_defaults(func=cmd_sweep)

    pr = sub.add_parser("profile", help="check a velocity-profile table u(z) (CSV)")
    pr.add_argument(
        "file", type=Path, help="CSV with columns z (m) and u, u_x, Ux, U_0 or U:0 (m/s)"
    )
    pr.set_defaults(func=cmd_profile)

    from grading.cli import add_arguments as grade_arguments

    g = sub.add_parser("grade", help="grade report bundles against the rubric (grading/README.md)")
    grade_arguments(g)
    g.set_defaults(func=cmd_grade)
    return p


def cmd_grade(args: argparse.Namespace) -> int:
    from grading.cli import run

    return run(args)


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    return func(args)


# sweep
def sweep_body(args: argparse.Namespace) -> dict[str, Any]:
    """The POST /api/sweeps body from the options (exercise preset and grid, then overrides)."""
    from sedlab import exercises

    body: dict[str, Any] = {"scene": {}}
    if args.exercise:
        ex = exercises.load().get(args.exercise)
        if ex is None or "sweep" not in ex:
            raise SystemExit(f"sedlab: no timing exercise {args.exercise!r}")
        body = {"scene": ex["preset"], **ex["sweep"], "label": ex["title"]}
    elif args.scene:
        body["scene"] = json.loads(args.scene.read_text())
    for item in args.set:
        key, _, value = item.partition("=")
        exercises.set_key(body["scene"], key, json.loads(value))
    for name in ("ranks", "grains", "modes", "repeats", "box"):
        if getattr(args, name) is not None:
            body[name] = getattr(args, name)
    body["oversubscribe"] = not args.no_oversubscribe
    return body


def cmd_sweep(args: argparse.Namespace) -> int:
    body = sweep_body(args)
    args.out.mkdir(parents=True, exist_ok=True)
    run = _sweep_remote if args.server else _sweep_local
    table, ok = run(args, body)
    if table is not None:
        print(format_table(table))
        print(
            f"\nfiles in {args.out}/: table.csv, fits.csv, weak.csv, model.csv, table.json, "
            "figures/ (model.svg: the machine model's prediction beside the measured runs)"
        )
    return 0 if ok else 1


def _sweep_local(args: argparse.Namespace, body: dict[str, Any]) -> tuple[Table | None, bool]:
    """The service's own queue, runner and sweep manager, in this process."""
    from sedlab.engine import MPI_ROOT_ENV
    from server.lab import Lab
    from server.models import SweepStatus
    from server.settings import Settings
    from server.sweeps import SWEEP_FILES, SweepRequest

    for name, value in MPI_ROOT_ENV.items():
        os.environ.setdefault(name, value)
    extra = {"cores": args.cores} if args.cores else {}
    lab = Lab.open(Settings(var_dir=args.out / "var", **extra))
    manager = lab.sweeps
    lab.start()
    try:
        sweep, errors = manager.submit("cli", SweepRequest(**body))
        if sweep is None:
            for e in errors:
                print(f"error: {e.field}: {e.message}", file=sys.stderr)
            return None, False
        last = ""
        while not sweep.done:
            if sweep.message != last:
                print(f"sedlab: {sweep.message}", file=sys.stderr, flush=True)
                last = sweep.message
            time.sleep(0.3)
        for name in SWEEP_FILES:
            if sweep.status is not SweepStatus.FAILED:
                dest = args.out / name
                dest.parent.mkdir(parents=True, exist_ok=True)
                try:
                    dest.write_bytes(manager.file(sweep, name).read_bytes())
                except ValueError as e:  # the model figure of a sweep on one rank count
                    print(f"sedlab: {name} not written: {e}", file=sys.stderr)
        print(f"sedlab: sweep {sweep.status.value}: {sweep.message}", file=sys.stderr)
        return manager.table(sweep), sweep.status is SweepStatus.SUCCEEDED
    finally:
        lab.close()


def _sweep_remote(args: argparse.Namespace, body: dict[str, Any]) -> tuple[Table | None, bool]:
    import httpx

    from server.sweeps import SWEEP_FILES, table_from_dict

    headers = {"Authorization": f"Bearer {args.token}"} if args.token else {}
    with httpx.Client(base_url=args.server, headers=headers, timeout=60) as client:
        r = client.post("/api/sweeps", json=body)
        if r.status_code != 202:
            print(f"error: {r.status_code}: {r.text}", file=sys.stderr)
            return None, False
        sweep = r.json()
        while sweep["status"] == "running":
            time.sleep(1)
            sweep = client.get(sweep["links"]["self"]).json()
            print(f"sedlab: {sweep['message']}", file=sys.stderr, flush=True)
        for name in SWEEP_FILES if sweep["status"] != "failed" else []:
            got = client.get(sweep["links"]["files"][name])
            if got.status_code != 200:
                print(f"sedlab: {name} not written: {got.text}", file=sys.stderr)
                continue
            dest = args.out / name
            dest.parent.mkdir(parents=True, exist_ok=True)
            dest.write_bytes(got.content)
        return table_from_dict(sweep["table"]), sweep["status"] == "succeeded"


def _num(v: Any, fmt: str) -> str:
    width = int(fmt.split(".")[0])
    return f"{'-':>{width}}" if v is None else format(v, fmt)


def format_table(table: Table) -> str:
    """The table as aligned text: what the lesson's students would tabulate by hand."""
    head = (
        f"{'mode':<11}{'grains':>7}{'ranks':>6}{'wall s':>9}{'spread%':>8}{'speedup':>8}"
        f"{'eff':>6}{'K-F e':>7}{'comp s':>8}{'comm s':>8}{'comm%':>6}  note"
    )
    lines = [f"machine: {table.cores} cores", head]
    for r in table.rows:
        flags = ["oversubscribed" if r["oversubscribed"] else "", "shared" if r["shared"] else ""]
        flags += [f"busy: {r['busy']}" if r.get("busy") else "", r.get("note") or ""]
        note = "; ".join(f for f in flags if f)
        lines.append(
            f"{r['mode']:<11}{r['grains']:>7}{r['ranks']:>6}{_num(r['wall_median_s'], '9.4f')}"
            f"{_num(r['spread_pct'], '8.1f')}{_num(r['speedup'], '8.2f')}"
            f"{_num(r['efficiency'], '6.2f')}{_num(r['karp_flatt'], '7.3f')}"
            f"{_num(r['compute_s'], '8.4f')}{_num(r['communication_s'], '8.4f')}"
            f"{_num(r['communication_pct'], '6.0f')}  {note}"
        )
    if table.weak:
        lines.append("\nweak scaling (grains per rank fixed):")
        for w in table.weak:
            lines.append(
                f"  {w['mode']:<11}{w['grains_per_rank']:>5} per rank {w['ranks']:>3} ranks "
                f"{w['grains']:>6} grains {w['wall_median_s']:9.4f} s  "
                f"efficiency {w['weak_efficiency']:.2f}"
            )
    for model in table.models:
        lines.append(f"\nmodel, {model['fit']['mode']} mode: predicted seconds per step")
        shown = [1, 16, 1024, 100_000]
        lines.append(f"  {'grains':>8}" + "".join(f"{f'{p} ranks':>13}" for p in shown))
        for s in model["strong"]:
            at = dict(zip(s["ranks"], s["step_s"], strict=True))
            lines.append(f"  {s['grains']:>8.0e}" + "".join(f"{at[p]:>13.3e}" for p in shown))
    lines += ["", *table.summary]
    return "\n".join(lines)


# profile
def cmd_profile(args: argparse.Namespace) -> int:
    from sedlab.profiles import ProfileError, read_profile

    try:
        rows = read_profile(args.file)
    except (ProfileError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(json.dumps({"fluid": {"profile": "table", "table": rows}}))
    return 0
