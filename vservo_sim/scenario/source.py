"""Where a scenario's tables come from: the shipped names (``scenarios/``, and its subfolders by ``folder/stem``), files
read safely (a regular file, bounded in size and nesting, UTF-8 TOML; anything else one line), and the dotted
overrides applied to the tables before validation (:func:`apply_overrides`, the one home of ``sweep --set``'s
``KEY=JSON`` strings, :func:`parse_overrides`). :mod:`vservo_sim.scenario.scenario` validates and builds them.
"""

from __future__ import annotations

import copy
import json
import os
import stat
import tomllib
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ..resources import SCENARIO_DIR

__all__ = [
    "ScenarioError",
    "MAX_FILE_BYTES",
    "MAX_DEPTH",
    "scenario_path",
    "list_scenarios",
    "parse_overrides",
    "apply_overrides",
    "display_path",
    "read_bytes",
    "read_toml",
]

#: The largest scenario file read (a TOML file of a few kB; anything this large is not a scenario).
MAX_FILE_BYTES = 1 << 20
#: The deepest nesting of tables and arrays read (a scenario nests five or six levels).
MAX_DEPTH = 32


class ScenarioError(InputError):
    """A scenario file is missing, unreadable or invalid; the message names the file and the key."""


def scenario_path(name_or_path: str | Path) -> Path:
    """A shipped scenario's file for a bare name (even when the current folder holds something of that name),
    else the given path. A name with a ``.toml`` suffix is always a path; so is one with a folder part, unless it
    names a shipped scenario of a subfolder (``robots/panda_cylinder``: ``scenarios/robots/panda_cylinder.toml``)."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or str(name_or_path).startswith(".") or p.is_absolute():
        return p
    if len(p.parts) > 1:
        shipped = SCENARIO_DIR / p.parent / f"{p.name}.toml"
        return shipped if shipped.is_file() else p
    shipped = SCENARIO_DIR / f"{name_or_path}.toml"
    if shipped.is_file() or not p.is_file():
        return shipped
    return p


def list_scenarios(folder: str | None = None) -> list[tuple[str, str]]:
    """``(name, description)`` of each shipped scenario, sorted by name; with ``folder``, those of that subfolder of
    ``scenarios/``, named ``folder/stem`` (``robots/panda_cylinder``, as :func:`load_scenario` takes them)."""
    out = []
    for p in sorted((SCENARIO_DIR if folder is None else SCENARIO_DIR / folder).glob("*.toml")):
        try:
            desc = str(read_toml(p, p.name).get("description", ""))
        except ScenarioError as exc:
            desc = f"(unreadable: {exc})"
        out.append((p.stem if folder is None else f"{folder}/{p.stem}", desc))
    return out


def parse_overrides(items: Iterable[str], what: str = "--set") -> dict[str, Any]:
    """``KEY=JSON`` strings (``vservo-sim sweep --set``) as dotted overrides: ``"task.lambda=0.5"`` gives
    ``{"task.lambda": 0.5}``; a value that is not JSON is a string (``task.interaction=mean``).

    Raises:
        InputError: an item without ``=``, or with an empty key (the message names ``what`` and the item).
    """
    out: dict[str, Any] = {}
    for item in items:
        key, sep, val = str(item).partition("=")
        if not sep or not key.strip():
            raise InputError(f"{what}: expected KEY=JSON, got {item!r}")
        try:
            out[key.strip()] = json.loads(val)
        except json.JSONDecodeError:
            out[key.strip()] = val
    return out


def _plain(value: Any) -> Any:
    """A numpy array or scalar as the list or number a TOML file would give (the schema reads those)."""
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    return value


def apply_overrides(raw: Mapping[str, Any], overrides: Mapping[str, Any] | Iterable[str] | None) -> dict[str, Any]:
    """A deep copy of the scenario tables ``raw`` with ``overrides`` set: dotted keys to values (None removes the
    key), or ``KEY=JSON`` strings (:func:`parse_overrides`); numpy values, in either, become lists and numbers.

    Raises:
        ScenarioError: an override through a key that is not a table.
        InputError: a ``KEY=JSON`` string without ``=``.
    """
    out = copy.deepcopy(_plain(raw))
    if overrides is None:
        return out
    if not isinstance(overrides, Mapping):
        if isinstance(overrides, str):
            overrides = [overrides]
        overrides = parse_overrides(overrides, "overrides")
    for k, v in overrides.items():
        _set_dotted(out, str(k), _plain(v))
    return out


def _set_dotted(d: dict, key: str, value: Any) -> None:
    """Set ``d["a"]["b"] = value`` for ``key = "a.b"``; ``value = None`` removes the key."""
    parts = key.split(".")
    for p in parts[:-1]:
        nxt = d.setdefault(p, {})
        if not isinstance(nxt, dict):
            raise ScenarioError(f"override {key}: {p} is not a table")
        d = nxt
    if value is None:
        d.pop(parts[-1], None)
    else:
        d[parts[-1]] = value


def display_path(path: Path) -> str:
    """How messages name a scenario file: relative to the current folder, else to ``scenarios/``, else as given."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except (ValueError, OSError, RuntimeError):  # RuntimeError: a symlink loop (Python < 3.13)
        try:
            return str(Path("scenarios") / path.resolve().relative_to(SCENARIO_DIR))
        except (ValueError, OSError, RuntimeError):
            return str(path)


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device")):  # fmt: skip
        if test(mode):
            return name
    return "not a regular file"


def read_bytes(path: Path, where: str, limit: int = MAX_FILE_BYTES) -> bytes:
    """The first ``limit + 1`` bytes of a regular file; anything else is refused before it is read.

    A FIFO, a device or a socket is refused from its ``stat`` (never opened, so nothing blocks); the file is
    then opened without blocking and checked again (``fstat``), so a swap between the two is refused too. A
    missing file, a symlink loop or a denied read is one line naming the reason.
    """
    try:
        mode = os.stat(path).st_mode
        if not stat.S_ISREG(mode):
            raise ScenarioError(f"{where}: is {_kind(mode)}, not a scenario file")
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise ScenarioError(f"{where}: cannot read: {exc.strerror or exc}") from exc
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise ScenarioError(f"{where}: is {_kind(mode)}, not a scenario file")
        with os.fdopen(fd, "rb") as fh:
            fd = -1
            return fh.read(limit + 1)
    except OSError as exc:
        raise ScenarioError(f"{where}: cannot read: {exc.strerror or exc}") from exc
    finally:
        if fd >= 0:
            os.close(fd)


def _depth(doc: Any) -> int:
    """How deeply tables and arrays nest in a parsed document (without recursion)."""
    deepest, stack = 0, [(doc, 0)]
    while stack:
        node, d = stack.pop()
        deepest = max(deepest, d)
        if d <= MAX_DEPTH:
            items = node.values() if isinstance(node, dict) else node if isinstance(node, list) else ()
            stack += [(v, d + 1) for v in items if isinstance(v, dict | list)]
    return deepest


def read_toml(path: Path, where: str) -> dict[str, Any]:
    """The parsed file; anything but a regular file, binary, non-UTF-8 and invalid TOML files, and tables or
    arrays nested deeper than :data:`MAX_DEPTH`, are one-line ScenarioErrors."""
    data = read_bytes(path, where)
    if len(data) > MAX_FILE_BYTES:
        raise ScenarioError(f"{where}: larger than {MAX_FILE_BYTES} bytes: not a scenario file")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"{where}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}): not a scenario file"
        ) from exc
    if "\x00" in text:
        raise ScenarioError(f"{where}: holds NUL bytes: a binary file, not a scenario file")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{where}: not valid TOML: {exc}") from exc
    except RecursionError:
        raise ScenarioError(f"{where}: tables or arrays nested too deeply: not a scenario file") from None
    if _depth(doc) > MAX_DEPTH:
        raise ScenarioError(f"{where}: tables or arrays nested deeper than {MAX_DEPTH} levels: not a scenario file")
    return doc
