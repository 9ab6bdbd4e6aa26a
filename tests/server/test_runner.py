"""The queue on two cores: twenty runs at once, never more than two ranks unless asked."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest

from server.runner import engine_message
from tests.server.conftest import LONG, SHORT, Lab


class RankCounter:
    """Samples /proc for sedsim processes working under a var/ folder; keeps the most seen."""

    def __init__(self, var: Path) -> None:
        self.var = str(var)
        self.most = 0
        self.samples = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def __enter__(self) -> RankCounter:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()

    def now(self) -> int:
        n = 0
        for proc in Path("/proc").iterdir():
            if not proc.name.isdigit():
                continue
            try:
                argv = (proc / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if argv and argv[0].endswith(b"sedsim") and any(self.var.encode() in a for a in argv):
                n += 1
        return n

    def _loop(self) -> None:
        while not self._stop.is_set():
            self.most = max(self.most, self.now())
            self.samples += 1
            time.sleep(0.05)


def most_ranks_at_once(runs: list[dict]) -> int:
    """From the store's start and end times: the largest sum of ranks over overlapping runs."""
    edges = sorted(
        [(r["started"], r["ranks"]) for r in runs] + [(r["finished"], -r["ranks"]) for r in runs],
        key=lambda e: (e[0], e[1]),
    )
    most = now = 0
    for _, delta in edges:
        now += delta
        most = max(most, now)
    return most


# 500 steps: what is checked is the queue (the ranks at once, the order, every run ending), which
# the runs' length does not change; SHORT's 5000 steps through MPI on two ranks take seconds
# each on a busy machine
TINY = {"time": {"duration": 0.005}}


@pytest.mark.timeout(180)
def test_twenty_at_once_on_two_cores(lab: Lab, tmp_path: Path) -> None:
    students = {name: lab.student(name) for name in ["ana", "ben", "cai", "dee", "eve"]}
    submitted: list[tuple[dict, str]] = []
    errors: list[str] = []

    def submit_four(who: dict[str, str]) -> None:
        for i in range(4):
            r = lab.client.post("/api/runs", json={"scene": TINY, "ranks": 1 + i % 2}, headers=who)
            if r.status_code == 202:
                submitted.append((who, r.json()["id"]))
            else:
                errors.append(r.text)

    with RankCounter(tmp_path / "var") as counter:
        threads = [threading.Thread(target=submit_four, args=(w,)) for w in students.values()]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert not errors and len(submitted) == 20
        done = [lab.finish(who, run_id, timeout=150) for who, run_id in submitted]
    assert [r["status"] for r in done] == ["succeeded"] * 20, [r["message"] for r in done]
    assert counter.samples > 50 and 1 <= counter.most <= 2, counter.most
    assert most_ranks_at_once(done) <= 2
    starts = sorted(done, key=lambda r: r["created"])
    assert [r["started"] for r in starts] == sorted(r["started"] for r in done)  # oldest first
    after = lab.client.post("/api/runs", json={"scene": TINY}, headers=students["ana"])
    assert after.status_code == 202  # the cap counts runs in flight, not runs ever made
    lab.finish(students["ana"], after.json()["id"])


@pytest.mark.timeout(60)
def test_student_over_the_cap_gets_429(lab: Lab) -> None:
    ana, ben = lab.student("ana"), lab.student("ben")
    runs = [lab.submit(ana, LONG, ranks=2) for _ in range(4)]
    over = lab.client.post("/api/runs", json={"scene": SHORT}, headers=ana)
    assert over.status_code == 429
    assert "ana already has 4 runs queued or running (the cap per student)" in over.json()["detail"]
    assert len(lab.client.get("/api/runs", headers=ana).json()) == 4
    other = lab.submit(ben, SHORT)  # the cap is per student
    for r in runs:
        assert lab.client.delete(r["links"]["cancel"], headers=ana).status_code == 202
    assert lab.finish(ben, other["id"])["status"] == "succeeded"
    assert {lab.finish(ana, r["id"])["status"] for r in runs} == {"cancelled"}


@pytest.mark.timeout(120)
def test_oversubscribed_run_gets_the_machine_to_itself(lab: Lab) -> None:
    who = lab.student("tim")
    before = lab.submit(who, SHORT)
    big = lab.submit(who, SHORT, ranks=4, oversubscribe=True)
    after = lab.submit(who, SHORT)
    runs = [lab.finish(who, r["id"]) for r in (before, big, after)]
    assert [r["status"] for r in runs] == ["succeeded"] * 3, [r["message"] for r in runs]
    first, big_done, last = runs
    assert big_done["timing"]["ranks"] == 4
    assert big_done["started"] >= first["finished"]
    assert last["started"] >= big_done["finished"]


def test_engine_message_keeps_the_engines_lines_once() -> None:
    stderr = "\n".join(
        [
            "sedsim: writing to out",
            "sedsim: numerical blow-up at step 4",
            "sedsim: a stable choice: time.dt <= 0.00073 s",
            "-----------------------------",
            "mpirun detected that one or more processes exited with non-zero status",
            "sedsim: numerical blow-up at step 4",
        ]
    )
    assert engine_message(stderr) == (
        "sedsim: numerical blow-up at step 4\nsedsim: a stable choice: time.dt <= 0.00073 s"
    )


def test_a_run_that_cannot_start_fails_and_the_queue_goes_on(lab_factory) -> None:
    lab = lab_factory(mpirun="/nonexistent/mpirun")
    who = lab.student("una")
    runs = [lab.submit(who, SHORT) for _ in range(2)]
    for run in runs:
        done = lab.finish(who, run["id"], timeout=20)
        assert done["status"] == "failed"
        assert "could not start the engine" in done["message"]
        assert "/nonexistent/mpirun" in done["message"]
