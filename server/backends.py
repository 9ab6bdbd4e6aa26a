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
    """mpirun started in a session of its own: Open MPI gives each rank its own process group,
    but every rank stays in mpirun's session, so the session is what is signalled."""

    def __init__(self, proc: subprocess.Popen[str]) -> None:
        self.proc = proc
        self.handle = proc.pid  # start_new_session: the pid is the session id

    def stdout_lines(self) -> Iterator[str]:
        assert self.proc.stdout is not None
        yield from self.proc.stdout

    def wait(self) -> int:
        code = self.proc.wait()
        self.proc.stdout and self.proc.stdout.close()
        return code

    def stop(self, grace_seconds: float) -> None:
        """SIGTERM to mpirun and every rank now, SIGKILL to those left after the grace period."""
        signal_session(self.handle, signal.SIGTERM)
        timer = threading.Timer(grace_seconds, signal_session, args=(self.handle, signal.SIGKILL))
        timer.daemon = True
        timer.start()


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
        members = session_members(handle)
        if any(str(folder.out) in cmdline for _, cmdline in members):  # pids get reused
            signal_session(handle, signal.SIGKILL)


def session_members(sid: int) -> list[tuple[int, str]]:
    """(pid, command line) of the live processes of a session; zombies are left out."""
    out = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            fields = (proc / "stat").read_text().rsplit(")", 1)[1].split()
            if fields[0] != "Z" and int(fields[3]) == sid:
                cmdline = (proc / "cmdline").read_bytes().replace(b"\0", b" ")
                out.append((int(proc.name), cmdline.decode(errors="replace")))
        except (OSError, ValueError, IndexError):
            continue
    return out


def signal_session(sid: int, sig: signal.Signals) -> None:
    for pid, _ in session_members(sid):
        try:
            os.kill(pid, sig)
        except (ProcessLookupError, PermissionError):
            pass
