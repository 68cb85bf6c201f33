"""A minimal TOML writer for tests that edit scenario files (the standard library reads TOML but cannot write it).

Tables become ``[a.b]`` sections, lists of tables ``[[a]]``, scalars and other lists inline values; floats
keep ``inf`` / ``nan``, so a test can write every value a TOML file can hold.
"""

from __future__ import annotations

import json
import math
from typing import Any


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {v!r} as TOML")


def _key(k: str) -> str:
    return k if k and all(c.isalnum() or c in "_-" for c in k) else json.dumps(k)


def _is_table_list(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def dumps(doc: dict[str, Any], prefix: str = "") -> str:
    """``doc`` as TOML text (``tomllib.loads(dumps(d)) == d`` for what TOML can hold)."""
    lines: list[str] = []
    nested: list[tuple[str, Any]] = []
    for k, v in doc.items():
        if isinstance(v, dict) or _is_table_list(v):
            nested.append((k, v))
        else:
            lines.append(f"{_key(k)} = {_value(v)}")
    for k, v in nested:
        name = f"{prefix}{_key(k)}"
        if isinstance(v, dict):
            lines += ["", f"[{name}]", dumps(v, f"{name}.")]
        else:
            for item in v:
                lines += ["", f"[[{name}]]", dumps(item, f"{name}.")]
    return "\n".join(lines)
