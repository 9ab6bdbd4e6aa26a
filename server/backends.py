"""Where runs execute. `local` starts mpirun here; a `slurm` backend would sit behind the same
protocol (launch gives a handle to read progress from, wait on and stop)."""

from __future__ import annotations

import os
import signal
import subprocess
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from server.rundir import RunDir
from server.settings import Settings

ROOT_OK = {"OMPI_ALLOW_RUN_AS_ROOT": "1", "OMPI_ALLOW_RUN_AS_ROOT_CONFIRM": "1"}


@dataclass(frozen=True)
class LaunchSpec:
    run_id: str
    ranks: int
    oversubscribe: bool
    folder: RunDir


class Execution(Protocol):
    handle: int  # what a later service can use to find the run again (pgid here, a job id on slurm)

    def stdout_lines(self) -> Iterator[str]: ...

    def wait(self) -> int: ...

    def stop(self, grace_seconds: float) -> None: ...


class Backend(Protocol):
    def slots(self) -> int: ...

    def launch(self, spec: LaunchSpec) -> Execution: ...

    def reclaim(self, handle: int, folder: RunDir) -> None:
        """End what a previous service left running for this run, if it is still there."""


class LocalExecution:
    def __init__(self, proc: subprocess.Popen[str]) -> None:
        self.proc = proc
        self.handle = proc.pid  # start_new_session: the pid is the process group id

    def stdout_lines(self) -> Iterator[str]:
        assert self.proc.stdout is not None
        yield from self.proc.stdout

    def wait(self) -> int:
        return self.proc.wait()

    def stop(self, grace_seconds: float) -> None:
        """SIGTERM to the whole group now, SIGKILL if it is still there after the grace period."""
        _kill_group(self.handle, signal.SIGTERM)
        timer = threading.Timer(grace_seconds, self._kill_if_alive)
        timer.daemon = True
        timer.start()

    def _kill_if_alive(self) -> None:
        if self.proc.poll() is None:
            _kill_group(self.handle, signal.SIGKILL)


class LocalBackend:
    def __init__(self, settings: Settings) -> None:
        self.settings = settings

    def slots(self) -> int:
        return self.settings.cores

    def command(self, spec: LaunchSpec) -> list[str]:
        s = self.settings
        return [
            s.mpirun,
            "-np",
            str(spec.ranks),
            *(["--oversubscribe"] if spec.oversubscribe else []),
            *s.mpirun_args,
            str(s.sedsim),
            str(spec.folder.scene),
            "-o",
            str(spec.folder.out),
        ]

    def launch(self, spec: LaunchSpec) -> LocalExecution:
        env = {**os.environ, **ROOT_OK}
        with open(spec.folder.stderr, "w") as err:
            proc = subprocess.Popen(
                self.command(spec),
                stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE,
                stderr=err,
                text=True,
                bufsize=1,
                env=env,
                cwd=spec.folder.root,
                start_new_session=True,
            )
        return LocalExecution(proc)

    def reclaim(self, handle: int, folder: RunDir) -> None:
        if _group_runs_in(handle, folder.out):
            _kill_group(handle, signal.SIGKILL)


def _kill_group(pgid: int, sig: signal.Signals) -> None:
    try:
        os.killpg(pgid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def _group_runs_in(pgid: int, out: Path) -> bool:
    """Whether a live process of group `pgid` was started on this run's folder (pids get reused)."""
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            stat = (proc / "stat").read_text()
            pgrp = int(stat.rsplit(")", 1)[1].split()[2])
            if pgrp == pgid and str(out) in (proc / "cmdline").read_bytes().decode(
                errors="replace"
            ):
                return True
        except (OSError, ValueError, IndexError):
            continue
    return False
