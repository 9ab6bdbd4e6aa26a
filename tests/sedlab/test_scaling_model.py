"""The machine model: fitted on synthetic timings made with known constants it must give back,
its crossover against the closed form, and fitted on real runs of the engine on 1 and 2 ranks."""

from __future__ import annotations

import json
import math
import random
import subprocess
from pathlib import Path

import pytest

from sedlab.engine import SEDSIM, mpi_env
from sedlab.figures import FORMATS, write_figure
from sedlab.scaling import TIMED_FIELDS, Sample, build_table
from sedlab.scaling_model import GRAINS, RANKS_TOP, Machine, Timed, fit_machine

ROOT = Path(__file__).resolve().parents[2]
C, ALPHA, BETA, GAMMA, EPS = 6e-9, 3e-6, 2e-10, 8e-6, 0.07


def synthetic(mode: str, ranks: list[int], grains: list[int], s: float = 1.0, noise: float = 0.0):
    """Runs timed exactly by the model's law (domain: 2.1 messages a step, halo 40 N^s bytes;
    replicated: an all-gather of 64 bytes a grain), with optional multiplicative noise."""
    rng = random.Random(3)
    steps, out = 200, []
    for n in grains:
        for p in ranks:
            if p == 1:
                m = b = gathers = gathered = red = 0.0
            elif mode == "domain":
                m, b, gathers, gathered, red = 2.1 * steps, 40 * n**s * steps, 0.0, 0.0, steps
            else:
                gathers, gathered, red = steps, 64 * n * (p - 1) / p * steps, steps
                m = b = 0.0
            msgs = m if mode == "domain" else gathers * (p - 1)
            byts = b if mode == "domain" else gathered

            def jitter(x: float) -> float:
                return x * (1 + rng.gauss(0, noise))

            out.append(
                Timed(
                    mode, n, p, steps,
                    compute_seconds=jitter(C * n / p * steps),
                    waiting_seconds=jitter(GAMMA * red * math.log2(p) + EPS * C * n / p * steps)
                    * (p > 1),
                    transfer_seconds=jitter(ALPHA * msgs + BETA * byts) if p > 1 else 0.0,
                    messages=m, message_bytes=b, gathers=gathers, gathered_bytes=gathered,
                    reductions=red,
                )
            )  # fmt: skip
    return out


def assert_constants(m: Machine | None) -> None:
    assert m is not None
    for got, want in [(m.c, C), (m.alpha, ALPHA), (m.beta, BETA), (m.gamma, GAMMA)]:
        assert got == pytest.approx(want, rel=1e-9)
    assert m.imbalance == pytest.approx(EPS, rel=1e-9)


def as_samples(runs: list[Timed]) -> list[Sample]:
    """Samples as a sweep makes them from the runs' timing.json."""
    return [
        Sample(
            t.mode, t.ranks, t.grains, 0,
            wall_seconds=t.compute_seconds + t.waiting_seconds + t.transfer_seconds,
            compute_seconds=t.compute_seconds, steps=t.steps,
            **{k: getattr(t, k) for k in TIMED_FIELDS[1:]},
        )
        for t in runs
    ]  # fmt: skip


@pytest.mark.parametrize("s", [1.0, 0.5])
def test_domain_fit_gives_back_its_constants(s: float) -> None:
    m = fit_machine(synthetic("domain", [1, 2, 4], [1000, 4000, 16000], s=s))
    assert m is not None
    assert_constants(m)
    assert m.halo_exponent == pytest.approx(s, rel=1e-9)
    assert m.halo_bytes == pytest.approx(40, rel=1e-9)
    assert m.messages_per_step == pytest.approx(2.1) and m.reductions_per_step == 1


def test_replicated_fit_gives_back_its_constants() -> None:
    m = fit_machine(synthetic("replicated", [1, 2, 4, 8], [500, 2000]))
    assert m is not None
    assert_constants(m)
    assert m.bytes_per_grain == pytest.approx(64)


def test_noisy_fit_stays_near_its_constants() -> None:
    m = fit_machine(synthetic("domain", [1, 2, 4, 8], [1000, 3000, 9000, 27000], noise=0.03))
    assert m is not None
    assert m.c == pytest.approx(C, rel=0.03) and m.gamma == pytest.approx(GAMMA, rel=0.1)
    assert m.imbalance == pytest.approx(EPS, rel=0.15)
    assert m.beta == pytest.approx(BETA, rel=0.15) and m.alpha == pytest.approx(ALPHA, rel=0.3)


def test_one_grain_count_takes_the_halo_exponent_from_the_box() -> None:
    runs = synthetic("domain", [1, 2], [5000], s=0.5)
    assert fit_machine(runs, box="scaled").halo_exponent == 0.5
    assert fit_machine(runs, box="fixed").halo_exponent == 1.0
    assert fit_machine(synthetic("domain", [1], [5000])) is None  # one rank: no communication


def test_crossover_matches_the_closed_form() -> None:
    """Replicated, bandwidth only: beta g N (p - 1) / p = c N / p at p = 1 + c / (beta g)."""
    beta = 2e-12  # a fast network: the crossover at 48 ranks
    m = Machine("replicated", C, 0.0, beta, 0.0, 0.0, 0, 0, 0, 64.0, 1.0, 1)
    want = 1 + C / (beta * 64)
    assert 40 < want < 50
    for n in GRAINS:
        assert m.crossover(n) == pytest.approx(want, rel=1e-9)
    # domain, latency only: alpha m = c N / p at p = c N / (alpha m), below RANKS_TOP or None
    d = Machine("domain", C, ALPHA, 0.0, 0.0, 0.0, 2.0, 0.0, 1.0, 0.0, 1.0, 1)
    assert d.crossover(1e6) == pytest.approx(C * 1e6 / (ALPHA * 2), rel=1e-9)
    assert d.crossover(1e9) is None and C * 1e9 / (ALPHA * 2) > RANKS_TOP


def test_table_carries_the_model_and_its_predictions() -> None:
    samples = as_samples(synthetic("domain", [1, 2, 4], [1000, 4000], s=0.5))
    table = build_table(samples, cores=4)
    (model,) = table.models
    assert all(c["ratio"] == pytest.approx(1, rel=1e-9) for c in model["checks"])
    strong = {s["grains"]: s for s in model["strong"]}
    assert sorted(strong) == GRAINS and strong[10**4]["ranks"][-1] == RANKS_TOP
    big = strong[10**9]
    assert big["speedup"][0] == 1 and max(big["speedup"]) > 1000
    weak = model["weak"][0]
    assert weak["efficiency"][0] == 1 and all(e <= 1 for e in weak["efficiency"])
    assert any("communication outweighs compute" in line for line in table.summary)
    json.dumps(table.to_dict())  # the page reads it as JSON


def engine_run(tmp: Path, ranks: int, grains: int, mode: str) -> Sample:
    out = tmp / f"{mode}-{ranks}-{grains}"
    tmp.mkdir(exist_ok=True)
    env = mpi_env()
    cmd = [str(SEDSIM), str(grains), f"parallel.mode={mode}", "time.duration=0.002", "-o", str(out)]
    if ranks > 1:
        cmd = ["mpirun", "-np", str(ranks), "--bind-to", "none", *cmd]
    subprocess.run(cmd, check=True, capture_output=True, env=env, timeout=120)
    t = json.loads((out / "timing.json").read_text())
    per = t["per_rank"]

    def mean(k: str) -> float:
        return sum(r[k] for r in per) / len(per)

    return Sample(
        mode, ranks, grains, 0, t["wall_seconds"], mean("compute_seconds"),
        mean("communication_seconds"), steps=t["steps"],
        **{k: mean(k) for k in ("waiting_seconds", "transfer_seconds", "messages",
                                "message_bytes", "gathers", "gathered_bytes", "reductions")},
    )  # fmt: skip


@pytest.mark.timeout(180)
def test_model_of_real_runs_on_one_and_two_ranks(tmp_path: Path) -> None:
    """The engine's counts are what its exchanges imply, and the model is fitted on its 1 and 2
    rank runs and checked against each of them. How close the fit's seconds come to the
    measured ones depends on what else the machine runs (on a loaded machine a 2-rank run's
    waits were seen at 20 times the prediction), so it is reported in each sweep's table and
    not asserted here; the fit on known timings is (test_domain_fit_gives_back_its_constants,
    test_noisy_fit_stays_near_its_constants)."""
    samples = [
        min(
            (engine_run(tmp_path / f"try{k}", p, n, mode) for k in range(2)),
            key=lambda s: s.wall_seconds or math.inf,
        )
        for mode in ("domain", "replicated")
        for n in (500, 2000)
        for p in (1, 2)
    ]
    steps = samples[0].steps
    for s in samples:
        if s.ranks == 1:
            assert (s.messages, s.gathers, s.reductions) == (0, 0, 0)
        elif s.mode == "replicated":  # one all-gather a step of each other grain's state:
            # 8 doubles, and 3 of spin since the `sedsim N` scene's rough bed has friction
            assert s.gathers == steps and s.reductions == steps and s.messages == 0
            assert s.gathered_bytes == steps * (8 + 3) * 8 * s.grains / 2
        else:  # two halo refreshes a step, plus the rebuilds' counts and migrations
            assert s.reductions == steps and s.gathers == 0 and s.messages >= 2 * steps
            assert s.message_bytes > 0
    table = build_table(samples, cores=2)
    assert [m["fit"]["mode"] for m in table.models] == ["domain", "replicated"]
    for model in table.models:
        assert 1e-9 < model["fit"]["c"] < 1e-5  # s per grain-step (the bench: about 7e-9)
        ratios = [c["ratio"] for c in model["checks"]]
        assert len(ratios) == 4 and all(0 < r < math.inf for r in ratios), model["checks"]


def test_model_figure_is_labelled(tmp_path: Path) -> None:
    samples = as_samples(synthetic("domain", [1, 2, 4], [1000, 4000], s=0.5))
    table = build_table(samples, cores=4)
    for fmt in FORMATS:
        write_figure(table, "model", tmp_path / f"model.{fmt}", fmt)
        assert (tmp_path / f"model.{fmt}").stat().st_size > 1000
    svg = (tmp_path / "model.svg").read_text()
    assert "per step (s)" in svg and "ranks p" in svg and "1e+09 grains" in svg
    with pytest.raises(ValueError, match="no model yet"):
        write_figure(build_table(samples[:1], cores=4), "model", tmp_path / "none.svg", "svg")
