"""The composition root: every part of the service, made once at start (Lab.open) over the one
SQLite file, and taken by the routes through server/deps.py."""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass, field
from pathlib import Path

from grading.gradebook import load_comments
from server.accounts import Accounts
from server.backends import Backend, HostfileBackend, LocalBackend, SlurmBackend
from server.checks import Checks
from server.db import open_db
from server.engine import Engine
from server.lti import Lti
from server.releases import Releases
from server.reports import Reports
from server.runner import Runner
from server.settings import Settings
from server.store import Store
from server.sweeps import SweepManager
from server.uploads import Uploads

BACKENDS = {"local": LocalBackend, "hostfile": HostfileBackend, "slurm": SlurmBackend}


def private_var(var: Path) -> None:
    """var/ holds sessions, rosters and every student's files: folders 0700, files 0600.

    The umask makes what the service (and the engine under it) creates private; the walk
    tightens what an older lab left readable."""
    os.umask(0o077)
    var.mkdir(parents=True, exist_ok=True)
    os.chmod(var, 0o700)
    marker = var / ".private"
    if marker.exists():
        return
    for root, _dirs, files in os.walk(var):
        os.chmod(root, 0o700)
        for f in files:
            path = os.path.join(root, f)
            if not os.path.islink(path):
                os.chmod(path, 0o600)
    marker.touch()


@dataclass
class Lab:
    settings: Settings
    store: Store
    accounts: Accounts
    engine: Engine
    runner: Runner
    checks: Checks
    sweeps: SweepManager
    reports: Reports
    releases: Releases
    uploads: Uploads
    instructor_token: str
    _lti: Lti | None = field(default=None, repr=False)
    _lti_lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    @classmethod
    def open(cls, settings: Settings) -> Lab:
        private_var(settings.var_dir)
        open_db(settings.db_path)
        store = Store(settings.db_path)
        backend: Backend = BACKENDS[settings.backend](settings)
        cores = backend.cores()  # a hostfile's slots, a Slurm partition's CPUs
        if cores:
            settings = settings.model_copy(update={"cores": cores})
        accounts = Accounts(
            settings.db_path,
            settings.signin_code_seconds,
            settings.password_memory_kib,
            settings.password_time_cost,
        )
        if accounts.course(settings.default_course) is None:
            accounts.add_course(settings.default_course, "sedlab")
        engine = Engine(settings.sedsim, settings.check_seconds)
        runner = Runner(store, backend, settings)
        s = settings
        bank = load_comments(s.comment_bank)
        reports = Reports(s.var_dir / "reports", store, s.runs_dir, bank)
        return cls(
            settings=settings,
            store=store,
            accounts=accounts,
            engine=engine,
            runner=runner,
            checks=Checks(s.check_concurrency, s.check_cap_per_student),
            sweeps=SweepManager(store, runner, engine, settings),
            reports=reports,
            releases=Releases(reports),
            uploads=Uploads(
                s.var_dir / "uploads", store, s.max_upload_bytes, s.max_uploads, s.sedsim
            ),
            instructor_token=settings.resolved_instructor_token(),
        )

    @property
    def lti(self) -> Lti:
        """Made on first use: the tool's key is generated then, on a lab's first LTI request."""
        with self._lti_lock:
            if self._lti is None:
                s = self.settings
                self._lti = Lti(s.lti_platforms, self.accounts, s.var_dir)
            return self._lti

    def start(self) -> None:
        """The runner's thread, which queues the sweeps' runs too."""
        self.runner.start()

    def close(self) -> None:
        self.runner.shutdown()
        self.store.close()
