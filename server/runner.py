"""The queue and the runs in flight: oldest first, never more ranks than cores unless asked."""

from __future__ import annotations

import json
import logging
import re
import threading
import time
from collections.abc import Callable
from typing import Any

from server.backends import Backend, Execution, LaunchSpec
from server.models import RunStatus
from server.rundir import RunDir
from server.settings import Settings
from server.storage import describe, free_bytes, is_storage_fault, space_word
from server.store import Run, Store

log = logging.getLogger("sedlab.runner")
PROGRESS = re.compile(r"^progress step=(\d+) steps=(\d+) t=(\S+)")
EXIT_OUTPUT = 4  # the engine's exit code for a file it could not write
LOST_MESSAGE = "the service stopped while this run was going; the frames it wrote are kept"


def engine_message(stderr: str) -> str:
    """The engine's own lines from a run's stderr (mpirun's banners left out), in order, once."""
    lines: list[str] = []
    for line in stderr.splitlines():
        if line.startswith(("error:", "sedsim:")) and not line.startswith("sedsim: writing to"):
            if line not in lines:
                lines.append(line)
    return "\n".join(lines)


def read_timing(folder: RunDir) -> dict[str, Any] | None:
    try:
        return json.loads(folder.timing.read_text())
    except (OSError, ValueError):
        return None


class Runner:
    def __init__(self, store: Store, backend: Backend, settings: Settings) -> None:
        self.store = store
        self.backend = backend
        self.settings = settings
        self._cond = threading.Condition()
        self._flight: dict[str, tuple[int, Execution]] = {}
        self._reasons: dict[str, tuple[RunStatus, str]] = {}
        self._detached: set[str] = set()
        self._watchers: list[threading.Thread] = []
        self._stopping = False
        self._kicked = False  # woken since the last round: no wait before the next
        self._rounds: list[Callable[[], None]] = []
        self._thread = threading.Thread(target=self._dispatch, name="sedlab-dispatch", daemon=True)

    def folder(self, run_id: str) -> RunDir:
        return RunDir.of(self.settings.runs_dir, run_id)

    # life cycle
    def start(self) -> None:
        self.recover()
        self._thread.start()

    def recover(self) -> None:
        """Runs a previous service left running: followed again where the backend can (a Slurm
        job), else lost now, their partial output kept."""
        for run in self.store.list(status=RunStatus.RUNNING):
            folder = self.folder(run.id)
            execution = None
            if run.job_id and run.backend == self.backend.name:
                execution = self.backend.resume(run.job_id, folder)
            if execution is not None:
                self._follow(run, execution, folder)
                continue
            self.store.update(
                run.id,
                status=RunStatus.LOST,
                finished=time.time(),
                message=LOST_MESSAGE,
                timing=read_timing(folder),
            )

    def shutdown(self) -> None:
        """Local runs stop as lost; batch jobs go on, for the next service to take up."""
        with self._cond:
            self._stopping = True
            for run_id in list(self._flight):
                if self.backend.outlives_service:
                    self._detached.add(run_id)
                    self._flight[run_id][1].detach()
                else:
                    self._stop(run_id, RunStatus.LOST, LOST_MESSAGE)
            self._cond.notify_all()
        for w in list(self._watchers):
            w.join(timeout=self.settings.cancel_grace_seconds + 5)
        self._thread.join(timeout=5)

    def each_round(self, step: Callable[[], None]) -> None:
        """Call step on each of the dispatch thread's rounds, outside the runner's lock (a sweep
        queueing its next run once its current one has ended)."""
        self._rounds.append(step)

    def wake(self) -> None:
        with self._cond:
            self._kicked = True
            self._cond.notify_all()

    def ranks_in_flight(self) -> int:
        with self._cond:
            return sum(r for r, _ in self._flight.values())

    # requests
    def cancel(self, run_id: str, who: str) -> None:
        message = f"cancelled by {who}; the frames it wrote stay downloadable"
        if self.store.update(
            run_id,
            only_if=RunStatus.QUEUED,
            status=RunStatus.CANCELLED,
            finished=time.time(),
            message=f"cancelled by {who} before it started",
        ):
            return
        with self._cond:
            if run_id in self._flight:
                self._stop(run_id, RunStatus.CANCELLED, message)
                return
            if run_id in self._detached:
                return
            # running in the store with nothing of it in flight here: it has no process left
            self.store.update(
                run_id,
                only_if=RunStatus.RUNNING,
                status=RunStatus.CANCELLED,
                finished=time.time(),
                message=f"cancelled by {who}; no process of it was left"
                + message.removeprefix(f"cancelled by {who}"),
                timing=read_timing(self.folder(run_id)),
            )

    # internals
    def _stop(self, run_id: str, reason: RunStatus, message: str) -> None:
        """Call with the lock held."""
        if run_id in self._reasons or run_id not in self._flight:
            return
        self._reasons[run_id] = (reason, message)
        self._flight[run_id][1].stop(self.settings.cancel_grace_seconds)

    def _fits(self, run: Run) -> bool:
        used = sum(r for r, _ in self._flight.values())
        if used + run.ranks <= self.backend.slots():
            return True
        return run.oversubscribe and used == 0

    def _dispatch(self) -> None:
        while True:
            with self._cond:
                if self._stopping:
                    return
                try:
                    self.store.flush()  # what a full disk refused earlier
                    if self._start_next():
                        continue
                except Exception:  # the store was busy, say: the queue goes on next round
                    log.exception("dispatch round failed")
            for step in self._rounds:
                try:
                    step()
                except Exception:  # the store was busy, say: tried again next round
                    log.exception("round step %s failed", getattr(step, "__qualname__", step))
            with self._cond:
                if not self._kicked and not self._stopping:
                    self._cond.wait(timeout=0.5)
                self._kicked = False

    def _start_next(self) -> bool:
        """Start the oldest queued run if it fits now; call with the lock held."""
        queued = self.store.list(status=RunStatus.QUEUED)
        if not queued or not self._fits(queued[0]):
            return False
        try:
            self._launch(queued[0])
        except Exception as e:  # a run that cannot start fails; the queue goes on
            log.exception("cannot start run %s", queued[0].id)
            why = describe(e, self.folder(queued[0].id).root) if is_storage_fault(e) else str(e)
            self.store.update(
                queued[0].id,
                status=RunStatus.FAILED,
                finished=time.time(),
                message=f"the service could not start the engine: {why}",
            )
        return True

    def _launch(self, run: Run) -> None:
        """Call with the lock held."""
        folder = self.folder(run.id)
        folder.root.mkdir(parents=True, exist_ok=True)
        folder.scene.write_text(json.dumps(run.scene, indent=1))
        if not self.store.update(
            run.id, only_if=RunStatus.QUEUED, status=RunStatus.RUNNING, started=time.time()
        ):
            return
        spec = LaunchSpec(run.id, run.ranks, run.oversubscribe, folder, run.wall_seconds)
        execution = self.backend.launch(spec)
        self.store.update(run.id, backend=self.backend.name, job_id=execution.handle)
        self._follow(run, execution, folder)

    def _follow(self, run: Run, execution: Execution, folder: RunDir) -> None:
        """Put the run in flight and watch it in a thread of its own."""
        self._flight[run.id] = (run.ranks, execution)
        watcher = threading.Thread(
            target=self._watch, args=(run, execution, folder), name=f"sedlab-run-{run.id[:8]}"
        )
        watcher.daemon = True
        self._watchers = [w for w in self._watchers if w.is_alive()] + [watcher]
        watcher.start()

    def _watch(self, run: Run, execution: Execution, folder: RunDir) -> None:
        ended = threading.Event()
        guard = threading.Thread(target=self._guard, args=(run, execution, ended), daemon=True)
        guard.start()
        last_write = 0.0
        progress: dict[str, Any] = {}
        said: dict[str, Any] | None = None
        try:
            for line in execution.stdout_lines():
                told = execution.scheduler()
                if told != said:  # a batch job waits, starts, ends: on the page at once
                    said = told
                    started = (told or {}).get("started")
                    self.store.update(
                        run.id, scheduler=told, **({"started": started} if started else {})
                    )
                m = PROGRESS.match(line)
                if not m:
                    continue
                progress = {"step": int(m[1]), "steps": int(m[2]), "sim_time": float(m[3])}
                if time.monotonic() - last_write >= self.settings.progress_interval_seconds:
                    self.store.update(run.id, **progress)
                    last_write = time.monotonic()
            detached = run.id in self._detached
            code = 0 if detached else execution.wait()
        finally:
            ended.set()
        with self._cond:
            self._flight.pop(run.id, None)
            if detached:  # it goes on without this service; the store keeps it running
                self._reasons.pop(run.id, None)
                return
            reason = self._reasons.pop(run.id, None)
            status, message = (
                reason
                or execution.verdict()
                or self._outcome(code, folder, execution.stderr_text())
            )
            self.store.update(
                run.id,
                **progress,
                status=status,
                finished=time.time(),
                exit_code=code,
                message=message,
                timing=read_timing(folder),
                scheduler=execution.scheduler(),
            )
            self._kicked = True
            self._cond.notify_all()

    def _guard(self, run: Run, execution: Execution, ended: threading.Event) -> None:
        """Stop the run once it has run (not waited in a queue) for its wall-time limit."""
        while not ended.wait(max(0.05, run.wall_seconds - execution.running_seconds())):
            if execution.running_seconds() >= run.wall_seconds:
                self._time_out(run)
                return

    def _time_out(self, run: Run) -> None:
        with self._cond:
            self._stop(
                run.id,
                RunStatus.TIMED_OUT,
                f"stopped at the wall-time limit of {run.wall_seconds:g} s; "
                "the frames it wrote stay downloadable",
            )

    def _outcome(self, code: int, folder: RunDir, stderr: str | None) -> tuple[RunStatus, str]:
        if stderr is None:
            try:
                stderr = folder.stderr.read_text(errors="replace")
            except OSError:
                stderr = ""
        words = engine_message(stderr)
        if code == 0:
            return RunStatus.SUCCEEDED, words or "done"
        if code in (2, 3) and words:
            return RunStatus.FAILED, words
        tail = "\n".join(stderr.strip().splitlines()[-20:])
        if code == EXIT_OUTPUT:
            full = free_bytes(folder.root) < self.settings.min_free_bytes
            what = "disk full" if full else "output error"
            where = space_word(folder.root)
            return RunStatus.FAILED, f"{what}: {words or tail} (engine exit 4; {where})"
        return RunStatus.FAILED, f"engine exit {code}: {words or tail}"
