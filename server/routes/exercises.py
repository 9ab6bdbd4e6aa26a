"""The lesson's exercises for the page: their texts, presets, open fields, ranges and rubric."""

from __future__ import annotations

from functools import lru_cache
from typing import Any

from fastapi import APIRouter, HTTPException
from pydantic import BaseModel, ConfigDict, Field

from sedlab import exercises
from server.errors import field_errors_response
from server.models import FieldError

router = APIRouter(prefix="/api", tags=["exercises"])


@lru_cache(maxsize=1)
def catalog() -> exercises.Catalog:
    return exercises.load()


class Changes(BaseModel):
    model_config = ConfigDict(extra="forbid")

    changes: dict[str, Any] = Field(
        default_factory=dict, description="dotted key -> value, for the fields the exercise opens"
    )


def _exercise(exercise_id: str) -> dict[str, Any]:
    ex = catalog().get(exercise_id)
    if ex is None:
        known = ", ".join(e["id"] for e in catalog().exercises)
        raise HTTPException(404, f"no exercise {exercise_id!r}; there are: {known}")
    return ex


@router.get("/exercises")
def list_exercises() -> dict[str, Any]:
    """Every exercise in order, in the layout of web/exercises.json."""
    return catalog().page()


@router.get("/exercises/{exercise_id}")
def get_exercise(exercise_id: str) -> dict[str, Any]:
    return _exercise(exercise_id)


@router.post("/exercises/{exercise_id}/scene", response_model=None)
def exercise_scene(exercise_id: str, body: Changes) -> Any:
    """The exercise's preset with a student's changes, each checked against the field's range."""
    ex = _exercise(exercise_id)
    scene, sweep, problems = exercises.apply_changes(ex, body.changes)
    if problems:
        return field_errors_response(
            [FieldError(field=p.field, message=p.message) for p in problems]
        )
    return {"exercise": exercise_id, "scene": scene, "run": ex.get("run", {}), "sweep": sweep}


@router.get("/ranges")
def ranges() -> dict[str, Any]:
    """Physically sensible values of every parameter a student may change, with sources."""
    return catalog().ranges


@router.get("/rubric")
def rubric() -> dict[str, Any]:
    """The rubric of the parameter-study report, every level described."""
    return catalog().rubric
