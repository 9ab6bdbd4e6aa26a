"""A single-node Slurm cluster on this machine for the tests: munged, slurmctld and slurmd.

Everything it writes (munge key and socket, slurm.conf, state, spool, logs) lives in one folder;
the daemons listen on 127.0.0.1 only, on ports picked free, and `stop()` ends exactly the
processes it started. `Cluster.unavailable()` names what is missing where no cluster can start.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import time
from pathlib import Path

from tests.ports import free_port

DAEMONS = ("munged", "slurmctld", "slurmd")
CLIENTS = ("sbatch", "squeue", "scancel", "sacct", "scontrol", "sinfo")
SBIN = (Path("/usr/sbin"), Path("/usr/bin"))


def _which(name: str) -> str | None:
    found = shutil.which(name)
    if found:
        return found
    for d in SBIN:
        if (d / name).exists():
            return str(d / name)
    return None


class Cluster:
    """One node named after this host, `cpus` CPUs, one partition `lab`, no accounting."""

    def __init__(self, root: Path, cpus: int, min_job_age: int = 300) -> None:
        self.root = root
        self.cpus = cpus
        self.min_job_age = min_job_age
        self.node = socket.gethostname().split(".")[0]
        self.conf = root / "slurm.conf"
        self.socket = root / "munge" / "munge.socket"
        self.procs: list[subprocess.Popen[bytes]] = []

    @staticmethod
    def unavailable() -> str | None:
        """Why no cluster can start here, or None."""
        missing = [n for n in DAEMONS + CLIENTS if _which(n) is None]
        if missing:
            return (
                f"Slurm or munge is not installed ({', '.join(missing)} missing): "
                "scripts/setup.sh installs slurmctld, slurmd, slurm-client and munge"
            )
        if os.geteuid() != 0:
            return "slurmd must run as root to start jobs, and these tests do not run as root"
        return None

    @property
    def env(self) -> dict[str, str]:
        """What a client (sbatch, squeue, ...) needs to find this cluster."""
        return {"SLURM_CONF": str(self.conf)}

    def write_conf(self) -> None:
        r = self.root
        for d in ("munge", "ctld", "spool", "log", "tmp", "pmix"):
            (r / d).mkdir(parents=True, exist_ok=True)
        (r / "munge").chmod(0o700)
        key = r / "munge" / "munge.key"
        key.write_bytes(os.urandom(1024))
        key.chmod(0o400)
        self.conf.write_text(
            "\n".join(
                [
                    "ClusterName=sedlabtest",
                    f"SlurmctldHost={self.node}(127.0.0.1)",
                    "SlurmUser=root",
                    "SlurmdUser=root",
                    f"SlurmctldPort={free_port()}",
                    f"SlurmdPort={free_port()}",
                    "AuthType=auth/munge",
                    "CredType=cred/munge",
                    f"AuthInfo=socket={self.socket}",
                    f"StateSaveLocation={r / 'ctld'}",
                    f"SlurmdSpoolDir={r / 'spool'}",
                    f"SlurmctldPidFile={r / 'slurmctld.pid'}",
                    f"SlurmdPidFile={r / 'slurmd.pid'}",
                    f"SlurmctldLogFile={r / 'log' / 'slurmctld.log'}",
                    f"SlurmdLogFile={r / 'log' / 'slurmd.log'}",
                    f"TmpFS={r / 'tmp'}",
                    # no cgroups in a container: processes are tracked by their parents
                    "ProctrackType=proctrack/linuxproc",
                    "TaskPlugin=task/none",
                    "SelectType=select/cons_tres",
                    "SelectTypeParameters=CR_Core",
                    "SchedulerType=sched/backfill",
                    "SchedulerParameters=bf_interval=1",
                    "MpiDefault=none",
                    "ReturnToService=2",
                    "JobAcctGatherType=jobacct_gather/none",
                    "AccountingStorageType=accounting_storage/none",
                    "JobCompType=jobcomp/none",
                    f"MinJobAge={self.min_job_age}",
                    "KillWait=2",
                    "InactiveLimit=0",
                    "SlurmctldTimeout=30",
                    "SlurmdTimeout=30",
                    "MessageTimeout=10",
                    f"NodeName={self.node} NodeAddr=127.0.0.1 CPUs={self.cpus} State=UNKNOWN",
                    "PartitionName=lab Nodes=ALL Default=YES MaxTime=INFINITE State=UP",
                    "",
                ]
            )
        )

    def write_mpi_conf(self) -> None:
        """srun --mpi=pmix keeps its clients' folders here, not in /tmp, where the job ids of
        an earlier cluster (which start at 1 again) would find theirs."""
        (self.root / "mpi.conf").write_text(f"PMIxCliTmpDirBase={self.root / 'pmix'}\n")

    def _start(self, args: list[str], log: str) -> None:
        out = open(self.root / "log" / log, "ab")
        self.procs.append(
            subprocess.Popen(
                args,
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=out,
                env={**os.environ, **self.env},
                start_new_session=True,
            )
        )

    def start(self, timeout: float = 30) -> None:
        """Start the three daemons in the foreground and wait until the node takes jobs."""
        self.write_conf()
        self.write_mpi_conf()
        r = self.root / "munge"
        self._start(
            [
                _which("munged") or "munged",
                "-F",
                "--force",
                f"--socket={self.socket}",
                f"--key-file={r / 'munge.key'}",
                f"--pid-file={r / 'munged.pid'}",
                f"--seed-file={r / 'munged.seed'}",
                f"--log-file={self.root / 'log' / 'munged.log'}",
            ],
            "munged.out",
        )
        self._wait(lambda: self.socket.exists(), timeout, "munged made no socket")
        self._start([_which("slurmctld") or "slurmctld", "-D", "-f", str(self.conf)], "ctld.out")
        self._start([_which("slurmd") or "slurmd", "-D", "-f", str(self.conf)], "slurmd.out")
        self._wait(self._node_idle, timeout, "the node did not come up idle")

    def _node_idle(self) -> bool:
        done = subprocess.run(
            ["sinfo", "-h", "-N", "-o", "%T"],
            capture_output=True,
            text=True,
            env={**os.environ, **self.env},
            timeout=10,
        )
        return done.returncode == 0 and done.stdout.strip().startswith("idle")

    def _wait(self, ok: object, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if any(p.poll() is not None for p in self.procs):
                break
            if ok():  # type: ignore[operator]
                return
            time.sleep(0.2)
        raise RuntimeError(f"{what}:\n{self.logs()}")

    def logs(self) -> str:
        out = []
        for p in sorted((self.root / "log").glob("*")):
            out.append(
                f"--- {p.name}\n" + "\n".join(p.read_text(errors="replace").splitlines()[-30:])
            )
        return "\n".join(out)

    def stop(self) -> None:
        """Cancel every job and wait for the node to end them, then SIGTERM each daemon it
        started (slurmd first) and SIGKILL what is left: a job step's slurmstepd outlives
        slurmd by design, so the processes that carry this cluster's slurm.conf or folder are
        ended too."""
        if self.procs and all(p.poll() is None for p in self.procs):
            self._cancel_all()
        for p in reversed(self.procs):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in reversed(self.procs):
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        self.procs.clear()
        for pid in self._leftovers():
            try:
                os.kill(pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass

    def _client(self, *args: str) -> str:
        done = subprocess.run(
            list(args), capture_output=True, text=True, env={**os.environ, **self.env}, timeout=10
        )
        return done.stdout

    def _cancel_all(self, timeout: float = 15) -> None:
        try:
            jobs = self._client("squeue", "-h", "-o", "%i").split()
            if jobs:
                self._client("scancel", *jobs)
            deadline = time.monotonic() + timeout
            while self._client("squeue", "-h", "-o", "%i").split():
                if time.monotonic() > deadline:
                    break
                time.sleep(0.2)
        except (OSError, subprocess.TimeoutExpired):
            pass

    def _leftovers(self) -> list[int]:
        """Live processes whose command line or environment names this cluster's folder."""
        mark = str(self.root).encode()
        out = []
        for proc in Path("/proc").iterdir():
            if not proc.name.isdigit() or int(proc.name) == os.getpid():
                continue
            try:
                if (proc / "stat").read_text().rsplit(")", 1)[1].split()[0] == "Z":
                    continue
                if (
                    mark in (proc / "cmdline").read_bytes()
                    or mark in (proc / "environ").read_bytes()
                ):
                    out.append(int(proc.name))
            except (OSError, IndexError):
                continue
        return out
