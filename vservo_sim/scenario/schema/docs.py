"""The schema for readers: the JSON Schema (``vservo-sim schema``) and the key table of docs/scenarios.md."""

from __future__ import annotations

import typing
from typing import Any

from pydantic import BaseModel

from ...values import _show
from .introspect import _members, _strip_annotated
from .models import ScenarioFile


def json_schema() -> dict[str, Any]:
    """The JSON Schema of scenario files (keys by their TOML names)."""
    return ScenarioFile.model_json_schema(by_alias=True)


def key_paths(model: type[BaseModel] = ScenarioFile, prefix: str = "") -> list[tuple[str, str]]:
    """Every key path of the schema with its description, depth first (``task.stop.max_iterations``, ...).

    Under a tagged union (targets, secondary tasks, target motion) the tag comes first, listing its values,
    and each key says which members have it: ``targets[].radius`` "the radius (m) (type: circle, cylinder,
    sphere)"; a key that members describe differently gives each description with its members."""
    out: list[tuple[str, str]] = []
    for name, field in model.model_fields.items():
        key = f"{prefix}{field.alias or name}"
        out.append((key, field.description or ""))
        members = _members(field.annotation)
        sub = key + ("[]" if typing.get_origin(_strip_annotated(field.annotation)) is list else "")
        tag = next((k for k in ("type", "law") if members and k in members[0].model_fields), None)
        if tag is None:
            for m in members:
                out += key_paths(m, f"{sub}.")
            continue
        values = [typing.get_args(m.model_fields[tag].annotation)[0] for m in members]
        out.append((f"{sub}.{tag}", "one of " + ", ".join(_show(v) for v in values)))
        owners: dict[str, dict[str, list[str]]] = {}  # key -> its description -> the members that give it
        for m, value in zip(members, values, strict=True):
            for k, d in key_paths(m, f"{sub}."):
                if k != f"{sub}.{tag}":
                    owners.setdefault(k, {}).setdefault(d, []).append(str(value))
        out += [
            (k, "; ".join(f"{d} ({tag}: {', '.join(v)})".strip() for d, v in by_text.items()))
            for k, by_text in owners.items()
        ]
    return out


def markdown_keys() -> str:
    """The key reference of docs/scenarios.md, generated from the schema (a test holds the docs equal to it)."""
    rows = ["| key | meaning |", "|---|---|"]
    rows += [f"| `{k}` | {d.replace('|', chr(92) + '|')} |" for k, d in key_paths()]
    return "\n".join(rows) + "\n"


DOCS_BEGIN, DOCS_END = "<!-- schema:begin -->", "<!-- schema:end -->"


def update_docs(path) -> bool:
    """Rewrite the key table between the schema markers of ``path`` (docs/scenarios.md); True if it changed."""
    from pathlib import Path

    path = Path(path)
    text = path.read_text()
    if text.count(DOCS_BEGIN) != 1 or text.count(DOCS_END) != 1:
        raise ValueError(f"expected one {DOCS_BEGIN} and one {DOCS_END} marker to write the key table between")
    if text.index(DOCS_END) < text.index(DOCS_BEGIN):
        raise ValueError(f"the markers are in reverse order: {DOCS_END} comes before {DOCS_BEGIN}")
    a, b = text.index(DOCS_BEGIN) + len(DOCS_BEGIN), text.index(DOCS_END)
    new = text[:a] + "\n" + markdown_keys() + text[b:]
    if new != text:
        path.write_text(new)
    return new != text
