"""A validation error as one line that names the key path and, for an unknown key, the closest valid one:
``task.lamda: unknown key (did you mean task.lambda?)``."""

from __future__ import annotations

import difflib
import typing
from collections.abc import Sequence
from typing import Annotated, Any

from pydantic import BaseModel, ValidationError

from ...values import _show
from .introspect import _strip_annotated
from .models import ScenarioFile


def _loc_text(loc: Sequence[str | int]) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _model_at(loc: Sequence[str | int], data: Any) -> type[BaseModel] | None:
    """The model class that validates the table at ``loc`` (following list items and tagged unions)."""
    annotation: Any = ScenarioFile
    node = data
    for part in loc:
        if isinstance(part, int):
            node = node[part] if isinstance(node, list) and part < len(node) else None
            inner = _strip_annotated(annotation)
            args = typing.get_args(inner)
            annotation = args[0] if typing.get_origin(inner) is list and args else None
            continue
        model = _resolve(annotation, node)
        if model is None:
            return None
        field = next((f for n, f in model.model_fields.items() if (f.alias or n) == part), None)
        if field is None:
            return None
        node = node.get(part) if isinstance(node, dict) else None
        annotation = field.annotation
    model = _resolve(annotation, node)
    return model if isinstance(model, type) and issubclass(model, BaseModel) else None


def _resolve(annotation: Any, node: Any) -> Any:
    """The BaseModel inside an annotation (list items, optional, a tagged union picked by the node's tag)."""
    args = typing.get_args(annotation)
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    if typing.get_origin(annotation) is Annotated:
        return _resolve(args[0], node)
    models = [m for m in (_resolve(a, node) for a in args) if m is not None]
    if not models:
        return None
    if len(models) == 1:
        return models[0]
    tag = next((k for k in ("type", "law") if k in models[0].model_fields), None)
    if tag and isinstance(node, dict):
        for m in models:
            lit = typing.get_args(m.model_fields[tag].annotation)
            if node.get(tag) in lit:
                return m
    return None


def _keys_of(model: type[BaseModel]) -> list[str]:
    return [f.alias or n for n, f in model.model_fields.items()]


def error_text(exc: ValidationError, data: Any) -> str:
    """One line for the first error: ``key.path: what is wrong`` (unknown keys name the closest valid key)."""
    errors = exc.errors(include_url=False)
    # an unknown key first: it often explains a missing one (``velocty`` for ``velocity``)
    errors.sort(key=lambda e: e["type"] != "extra_forbidden")
    first = errors[0]
    loc = [p for p in first["loc"] if not (isinstance(p, str) and p.startswith("function-"))]
    # drop the union member names pydantic adds to the location (e.g. "cylinder" under a discriminated union)
    loc = _strip_tags(loc, data)
    where = _loc_text(loc)
    kind = first["type"]
    more = f" (and {len(errors) - 1} more problem{'s' if len(errors) > 2 else ''})" if len(errors) > 1 else ""
    if kind == "extra_forbidden":
        model = _model_at(loc[:-1], data)
        valid = _keys_of(model) if model is not None else []
        lower = {v.lower(): v for v in valid}
        close = [lower[c] for c in difflib.get_close_matches(str(loc[-1]).lower(), list(lower), n=1, cutoff=0.6)]
        prefix = _loc_text(loc[:-1])
        if close:
            hint = f"did you mean {prefix + '.' if prefix else ''}{close[0]}?"
        else:
            hint = f"valid keys here: {', '.join(valid)}" if valid else "no keys are allowed here"
        return f"{where}: unknown key ({hint}){more}"
    if kind == "missing":
        return f"{where}: missing{more}"
    if kind in ("literal_error", "union_tag_invalid"):
        ctx = first.get("ctx", {})
        expected = ctx.get("expected") or ctx.get("expected_tags") or ""
        options = expected.replace("'", "").replace(" or ", ", ")
        got = first.get("input") if kind == "literal_error" else ctx.get("tag")
        if kind == "union_tag_invalid":
            where = _loc_text([*loc, ctx.get("discriminator", "type").strip("'")])
        return f"{where}: expected one of {options}, got {_show(got)}{more}"
    if kind == "union_tag_not_found":
        tag = first.get("ctx", {}).get("discriminator", "type").strip("'")
        node = first.get("input")
        keys = list(node) if isinstance(node, dict) else []
        close = difflib.get_close_matches(tag, [str(k) for k in keys], n=1, cutoff=0.5)
        hint = f" (the table has {close[0]!r}: did you mean {tag}?)" if close else ""
        return f"{_loc_text([*loc, tag])}: missing{hint}{more}"
    if kind in ("model_type", "model_attributes_type", "dict_type"):
        return f"{where}: expected a table, got {_show(first.get('input'))}{more}"
    if kind in ("list_type", "too_short", "too_long"):
        return f"{where}: {first['msg'].lower()}, got {_show(first.get('input'))}{more}"
    if kind == "string_type":
        return f"{where}: expected a string, got {_show(first.get('input'))}{more}"
    return f"{where}: {first['msg']}{more}" if where else f"{first['msg']}{more}"


#: Keys whose value is a tagged union (directly, or as list items): pydantic puts the tag in error locations.
_UNION_KEYS = {"targets", "secondary", "target_motion", "phases", "metrics"}


def _strip_tags(loc: list, data: Any) -> list:
    """Remove the tag pydantic inserts into locations under tagged unions (``targets.0.cylinder.radius``)."""
    out: list = []
    for i, part in enumerate(loc):
        prev = loc[i - 1] if i else None
        under_union = prev in _UNION_KEYS or (isinstance(prev, int) and i >= 2 and loc[i - 2] in _UNION_KEYS)
        if under_union and isinstance(part, str) and not (isinstance(prev, str) and prev == "targets"):
            continue
        out.append(part)
    return out
