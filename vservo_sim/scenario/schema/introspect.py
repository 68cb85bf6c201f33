"""Reading pydantic annotations: the model inside an ``Annotated`` / optional type, a union's member models."""

from __future__ import annotations

import types
import typing
from typing import Annotated, Any, Union

from pydantic import BaseModel


def _strip_annotated(annotation: Any) -> Any:
    while typing.get_origin(annotation) is Annotated:
        annotation = typing.get_args(annotation)[0]
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if typing.get_origin(annotation) in (Union, types.UnionType) and len(args) == 1:
        return _strip_annotated(args[0])
    return annotation


def _members(annotation: Any) -> list[type[BaseModel]]:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    out: list[type[BaseModel]] = []
    for a in typing.get_args(annotation):
        for m in _members(a):
            if m not in out:
                out.append(m)
    return out


def _is_tagged(annotation: Any) -> bool:
    """Whether ``annotation`` holds a discriminated union (``Field(discriminator=...)``), itself or as the items of
    a list, optional or not (the models inside are not searched)."""
    if typing.get_origin(annotation) is Annotated:
        inner, *meta = typing.get_args(annotation)
        return any(getattr(m, "discriminator", None) for m in meta) or _is_tagged(inner)
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return False
    return any(_is_tagged(a) for a in typing.get_args(annotation))


def tagged_keys(model: type[BaseModel]) -> set[str]:
    """The keys, at any depth under ``model``, whose value is a tagged union, directly or as list items."""
    out: set[str] = set()
    seen: set[type[BaseModel]] = set()
    todo = [model]
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        for name, field in m.model_fields.items():
            if _is_tagged(field.annotation):
                out.add(field.alias or name)
            todo += _members(field.annotation)
    return out
