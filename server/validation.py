"""A run request checked against the engine's scene rules and the service's own limits."""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Any

from server.engine import Engine, ScenePlan
from server.models import FieldError, RunRequest
from server.settings import Settings


@dataclass(frozen=True)
class AcceptedRun:
    scene: dict[str, Any]
    plan: ScenePlan
    mode: str
    wall_seconds: float


def check_request(
    req: RunRequest, engine: Engine, settings: Settings
) -> tuple[AcceptedRun | None, list[FieldError]]:
    errors = _run_errors(req, settings)
    if bad := _non_finite(req.scene):
        return None, errors + bad
    scene = copy.deepcopy(req.scene)
    if req.mode is not None:
        parallel = scene.setdefault("parallel", {})
        if isinstance(parallel, dict):
            parallel["mode"] = req.mode
    resolved, scene_errors = engine.check(scene)
    if req.mode is not None:
        for e in scene_errors:
            if e.field == "parallel.mode":
                e.field = "mode"
    errors += scene_errors
    if resolved is None:
        return None, errors
    plan = ScenePlan.of(resolved)
    errors += _plan_errors(plan, settings)
    if errors:
        return None, errors
    wall = req.wall_seconds if req.wall_seconds is not None else settings.default_wall_seconds
    mode = str(resolved.get("parallel", {}).get("mode", ""))
    return AcceptedRun(resolved, plan, mode, min(wall, settings.max_wall_seconds)), []


def _non_finite(value: Any, path: str = "") -> list[FieldError]:
    """JSON has no Infinity or NaN (1e400 parses to inf): name such numbers before the engine."""
    if isinstance(value, float) and not math.isfinite(value):
        return [FieldError(field=path or "scene", message=f"{value} is not a finite number")]
    if isinstance(value, dict):
        return [e for k, v in value.items() for e in _non_finite(v, f"{path}.{k}" if path else k)]
    if isinstance(value, list):
        return [e for i, v in enumerate(value) for e in _non_finite(v, f"{path}[{i}]")]
    return []


def _run_errors(req: RunRequest, settings: Settings) -> list[FieldError]:
    errors = []
    if req.ranks > settings.max_ranks:
        errors.append(
            FieldError(
                field="ranks", message=f"{req.ranks} ranks; allowed 1 to {settings.max_ranks}"
            )
        )
    elif req.ranks > settings.cores and not req.oversubscribe:
        errors.append(
            FieldError(
                field="ranks",
                message=f"{req.ranks} ranks but this machine has {settings.cores} cores; "
                "ask for oversubscribe to run more ranks than cores",
            )
        )
    if req.wall_seconds is not None and req.wall_seconds > settings.max_wall_seconds:
        errors.append(
            FieldError(
                field="wall_seconds",
                message=f"{req.wall_seconds:g} s; allowed up to {settings.max_wall_seconds:g} s",
            )
        )
    return errors


def _plan_errors(plan: ScenePlan, settings: Settings) -> list[FieldError]:
    limits = [
        ("particles.count", plan.grains, settings.max_grains, "grains"),
        ("time.duration", plan.steps, settings.max_steps, "steps (time.duration / time.dt)"),
        (
            "output.interval",
            plan.frames * plan.grains,
            settings.max_stored_values,
            "stored frames x grains",
        ),
    ]
    return [
        FieldError(field=field, message=f"{value} {what}; this service allows at most {limit}")
        for field, value, limit, what in limits
        if value > limit
    ]
