"""Scaling sweeps and exercises through the API, with the real engine and mpirun."""

from __future__ import annotations

import csv
import io
import subprocess
import sys
import time

from cli.commands import format_table
from server.sweeps import table_from_dict
from tests.server.conftest import Lab

# The many-grain scene, short: 1000 steps.
SCENE = {
    "domain": {"size": [0.01, 0.01, 0.01]},
    "fluid": {"depth": 0.01},
    "bed": {"kind": "rough"},
    "initial": {"placement": "random", "velocity": [0, 0, 0]},
    "time": {"duration": 0.01},
    "output": {"interval": 0.005},
}


def finish_sweep(lab: Lab, who: dict[str, str], sweep: dict, timeout: float = 120) -> dict:
    deadline = time.monotonic() + timeout
    while sweep["status"] == "running" and time.monotonic() < deadline:
        time.sleep(0.2)
        sweep = lab.client.get(sweep["links"]["self"], headers=who).json()
    return sweep


def test_small_sweep_end_to_end(lab: Lab) -> None:
    who = lab.student("ada")
    body = {"scene": SCENE, "ranks": [1, 2], "grains": [100, 200], "repeats": 2}
    r = lab.client.post("/api/sweeps", json=body, headers=who)
    assert r.status_code == 202, r.text
    sweep = finish_sweep(lab, who, r.json())
    assert sweep["status"] == "succeeded", sweep["message"]
    assert sweep["runs_done"] == sweep["runs_total"] == 8
    table = sweep["table"]
    print(format_table(table_from_dict(table)))  # the measured numbers, with pytest -s
    assert table["cores"] == 2 and not table["failed"]
    rows = {(r["grains"], r["ranks"]): r for r in table["rows"]}
    assert set(rows) == {(100, 1), (100, 2), (200, 1), (200, 2)}
    for (_, p), row in rows.items():
        assert (
            row["repeats"] == 2 and row["wall_min_s"] <= row["wall_median_s"] <= row["wall_max_s"]
        )
        assert not row["oversubscribed"] and not row["shared"]  # one run at a time
        assert row["compute_s"] > 0
        assert (row["communication_s"] > 0) == (p > 1)
    assert rows[(100, 1)]["speedup"] == 1.0
    assert rows[(200, 2)]["karp_flatt"] is not None
    assert {f["grains"] for f in table["fits"]} == {100, 200}
    assert [w["grains_per_rank"] for w in table["weak"]] == [100, 100]  # 100 on 1, 200 on 2
    # every point is a run of its own in the normal queue, owned by the student
    runs = lab.client.get("/api/runs", headers=who).json()
    assert len(runs) == 8 and all(r["status"] == "succeeded" for r in runs)
    assert sorted(r["ranks"] for r in runs) == [1, 1, 1, 1, 2, 2, 2, 2]
    assert {r["sweep_id"] for r in runs} == {sweep["id"]}  # the page keeps them off the history
    # downloads
    files = sweep["links"]["files"]
    got = lab.client.get(files["table.csv"], headers=who)
    assert got.status_code == 200 and got.headers["content-type"].startswith("text/csv")
    assert len(list(csv.DictReader(io.StringIO(got.text)))) == 4
    (model,) = table["models"]  # the machine model, fitted on the sweep's runs
    assert model["fit"]["mode"] == "replicated" and model["fit"]["c"] > 0
    assert {(c["grains"], c["ranks"]) for c in model["checks"]} == set(rows)
    got = lab.client.get(files["model.csv"], headers=who)
    assert got.status_code == 200 and "crossover_ranks" in got.text.splitlines()[0]
    for name in (
        "figures/speedup.svg",
        "figures/efficiency.png",
        "figures/time.svg",
        "figures/model.svg",
    ):
        got = lab.client.get(files[name], headers=who)
        assert got.status_code == 200 and len(got.content) > 1000, name
    assert lab.client.get(files["table.json"], headers=who).json()["rows"] == table["rows"]
    # others cannot see it
    assert lab.client.get(sweep["links"]["self"], headers=lab.student("bob")).status_code == 404
    listed = lab.client.get("/api/sweeps", headers=who).json()
    assert [s["id"] for s in listed] == [sweep["id"]]


def test_bad_sweeps_are_refused_with_reasons(lab: Lab) -> None:
    who = lab.student("cy")
    r = lab.client.post(
        "/api/sweeps", json={"scene": SCENE, "grains": [10, 10**7], "ranks": [1]}, headers=who
    )
    assert r.status_code == 422
    assert any("grains=10000000" in e["message"] for e in r.json()["errors"])
    r = lab.client.post(
        "/api/sweeps",
        json={"scene": SCENE, "grains": [10], "ranks": [1, 4], "oversubscribe": False},
        headers=who,
    )
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "ranks"
    r = lab.client.post("/api/sweeps", json={"grains": [0]}, headers=who)
    assert r.status_code == 422
    assert lab.client.get("/api/runs", headers=who).json() == []  # nothing queued


def test_cancel_a_sweep(lab: Lab) -> None:
    who = lab.student("dee")
    long = {**SCENE, "time": {"duration": 5}}
    r = lab.client.post(
        "/api/sweeps", json={"scene": long, "grains": [50], "ranks": [1, 2]}, headers=who
    )
    assert r.status_code == 202, r.text
    sweep = r.json()
    r = lab.client.delete(sweep["links"]["cancel"], headers=who)
    assert r.status_code == 202 and r.json()["status"] == "cancelled"
    runs = lab.client.get("/api/runs", headers=who).json()
    assert len(runs) == 1  # the rest were never queued
    run = lab.finish(who, runs[0]["id"])
    assert run["status"] == "cancelled"


def test_exercises_are_served_and_their_ranges_enforced(lab: Lab) -> None:
    listed = lab.client.get("/api/exercises").json()
    ids = [e["id"] for e in listed["exercises"]]
    assert ids[:2] == ["single-grain-run", "single-grain-study"] and len(ids) == 12
    study = lab.client.get("/api/exercises/single-grain-study").json()
    assert study["rubric"][0]["levels"]["5"]
    assert lab.client.get("/api/exercises/nope").status_code == 404
    url = "/api/exercises/single-grain-study/scene"
    ok = lab.client.post(url, json={"changes": {"particles.diameter": 1e-3}})
    assert ok.status_code == 200 and ok.json()["scene"]["particles"]["diameter"] == 1e-3
    bad = lab.client.post(url, json={"changes": {"particles.diameter": 0.05}})
    assert bad.status_code == 422 and bad.json()["errors"][0]["field"] == "particles.diameter"
    assert "6.25e-05 to 0.002 m" in bad.json()["errors"][0]["message"]
    assert lab.client.get("/api/ranges").json()["parameters"]["fluid.density"]["max"] == 999.97
    assert lab.client.get("/api/rubric").json()["exercise"] == "single-grain-study"


def test_points_taken_beside_other_work_are_marked_busy(lab: Lab) -> None:
    """Two processes spinning on the cores while the sweep runs: every row is marked busy, with
    the load or the CPU time the others used, and the engine time is kept apart from start-up."""
    burn = "import time\nend = time.time() + 60\nwhile time.time() < end: pass"
    hogs = [subprocess.Popen([sys.executable, "-c", burn]) for _ in range(2)]
    try:
        time.sleep(1.5)  # the load shows in /proc/stat at once, in the load average slowly
        who = lab.student("bea")
        body = {"scene": SCENE, "ranks": [1], "grains": [50, 100], "repeats": 1}
        r = lab.client.post("/api/sweeps", json=body, headers=who)
        assert r.status_code == 202, r.text
        sweep = finish_sweep(lab, who, r.json())
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    assert sweep["status"] == "succeeded", sweep["message"]
    for row in sweep["table"]["rows"]:
        assert row["busy"] and "other work used" in row["busy"], row
        assert row["load_before_max"] is not None and row["steal_pct_max"] is not None
        assert row["launch_s"] > 0 and row["wall_median_s"] > 0
    got = lab.client.get(sweep["links"]["files"]["table.csv"], headers=who)
    assert all(row["busy"] for row in csv.DictReader(io.StringIO(got.text)))
