"""Typed values of input files: finite numbers in stated ranges, vectors, flags, and the strict table ``Section``.

Each value type checks a value without coercing it between types and says what it expected in one line
(``expected a positive number, got -1``). They sit below the features, whose modules declare their scenario-file
target models with them; the scenario schema (:mod:`vservo_sim.scenario.schema`) builds every other table from them.
"""

from __future__ import annotations

import json
import math
from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, field_validator
from pydantic_core import PydanticCustomError

#: The most characters of a value quoted in an error message (a 1000-point list is cut, not dumped).
MAX_SHOWN = 80


def _show(value: Any, limit: int = MAX_SHOWN) -> str:
    """A value as the file wrote it (JSON, else ``repr``), cut to ``limit`` characters with its size said."""
    try:
        text = json.dumps(value, allow_nan=False)
    except (TypeError, ValueError, RecursionError):
        text = repr(value)
    if len(text) <= limit:
        return text
    size = f" ({len(value)} items)" if isinstance(value, list | dict) else f" ({len(text)} characters)"
    return text[: limit - 4] + " ..." + size


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _number(kind: str, lo: float | None = None, hi: float | None = None, *, lo_open: bool = False):
    """A finite float within [lo, hi] (``lo_open``: lo excluded); the error says ``expected <kind>, got <v>``."""

    def check(v: Any) -> float:
        ok = _is_number(v) and math.isfinite(v)
        if ok and lo is not None:
            ok = v > lo if lo_open else v >= lo
        if ok and hi is not None:
            ok = v <= hi
        if not ok:
            raise PydanticCustomError("vs_number", "expected {kind}, got {got}", {"kind": kind, "got": _show(v)})
        return float(v)

    bounds: dict[str, float] = {}
    if lo is not None:
        bounds["gt" if lo_open else "ge"] = lo
    if hi is not None:
        bounds["le"] = hi
    return Annotated[float, BeforeValidator(check), Field(**bounds)]


def _integer(lo: int, hi: int):
    def check(v: Any) -> int:
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise PydanticCustomError(
                "vs_integer", "expected an integer in [{lo}, {hi}], got {got}", {"lo": lo, "hi": hi, "got": _show(v)}
            )
        return v

    return Annotated[int, BeforeValidator(check), Field(ge=lo, le=hi)]


def _vector(n: int | None, kind: str = "numbers", *, positive: bool = False, nonneg: bool = False, nonzero=False):
    """A list of ``n`` finite numbers (any length >= 1 when ``n`` is None)."""

    def check(v: Any) -> list[float]:
        ok = isinstance(v, list) and (len(v) == n if n is not None else len(v) >= 1)
        ok = ok and all(_is_number(x) and math.isfinite(x) for x in v)
        if ok and positive:
            ok = all(x > 0 for x in v)
        if ok and nonneg:
            ok = all(x >= 0 for x in v)
        if ok and nonzero:
            ok = math.fsum(x * x for x in v) > 1e-18
        if not ok:
            what = f"a list of {n} {kind}" if n is not None else f"a list of {kind}"
            raise PydanticCustomError("vs_vector", "expected {what}, got {got}", {"what": what, "got": _show(v)})
        return [float(x) for x in v]

    size = {} if n is None else {"min_length": n, "max_length": n}
    return Annotated[list[float], BeforeValidator(check), Field(**size)]


def _flag():
    def check(v: Any) -> bool:
        if not isinstance(v, bool):
            raise PydanticCustomError("vs_bool", "expected true or false, got {got}", {"got": _show(v)})
        return v

    return Annotated[bool, BeforeValidator(check)]


Vec3 = _vector(3)
Vec6 = _vector(6)
Direction = _vector(3, "numbers, not all zero", nonzero=True)
Positive = _number("a positive number", 0.0, lo_open=True)
NonNegative = _number("a non-negative number", 0.0)
Radius = _number("a radius in (0, 1000] m", 0.0, 1e3, lo_open=True)
Flag = _flag()


class Section(BaseModel):
    """A table of the file: unknown keys are refused, values are never coerced between types."""

    model_config = ConfigDict(extra="forbid", populate_by_name=False, frozen=True)


Selection = Union[Literal["reduced", "length"], list[str]]  # noqa: UP007 (pydantic's union of a literal and a list)


class _Target(Section):
    features: Selection | None = Field(
        default=None, description='a selection: "reduced" (sphere), "length" (segment) or component names'
    )

    @field_validator("features")
    @classmethod
    def _unique_components(cls, features: str | list[str] | None) -> str | list[str] | None:
        if isinstance(features, list):
            twice = sorted({c for c in features if features.count(c) > 1})
            if twice:
                raise PydanticCustomError(
                    "vs_features",
                    "names a component twice ({twice}): {got}",
                    {"twice": ", ".join(twice), "got": _show(features)},
                )
        return features



class _Axis(Section):
    """A straight line in space: a point on it and its direction (object frame)."""

    point: Vec3 = Field(description="a point on the line, axis or edge (object frame, m)")
    direction: Direction = Field(description="its direction")


class _Round(Section):
    """A sphere or a circle: its centre and radius (object frame)."""

    center: Vec3 = Field(description="the centre (object frame, m)")
    radius: Radius = Field(description="the radius (m)")

