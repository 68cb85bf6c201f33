"""A run's files: checked before the first iteration, locked against a second run, written atomically.

- :func:`check_out_dir` / :func:`check_file_path` refuse, before anything runs, an empty argument, a file where
  a folder is expected (or the reverse) and a place that cannot be written (they try it).
- :class:`OutputLock` holds ``DIR/.vservo-sim.lock`` (``fcntl.flock``) for the whole run: a second run given
  the same folder refuses at once, naming the first one's process id. The lock file stays (deleting it would
  let two runs hold "the" lock at once); it holds the owner's pid.
- :func:`write_outputs` writes ``summary.json`` and ``trace.csv`` through a temporary file and a rename, each
  whole or absent; the stale pair of a previous run is removed when the lock is taken, so a folder never holds
  one run's summary beside another's trace.
- ``summary.json`` is strict JSON (:func:`strict_json`): a number that is missing or not finite is ``null``,
  and ``summary["missing"][key]`` says why.
"""

from __future__ import annotations

import csv
import fcntl
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

from ..errors import OutputPathError, OutputWriteError
from ..geometry import DOF_NAMES
from ..loop.runner import RunResult

__all__ = [
    "SUMMARY",
    "TRACE",
    "check_out_dir",
    "check_file_path",
    "OutputLock",
    "write_outputs",
    "write_json",
    "strict_json",
]

SUMMARY, TRACE, LOCK = "summary.json", "trace.csv", ".vservo-sim.lock"


def _probe_writable(folder: Path, what: str) -> None:
    try:
        fd, probe = tempfile.mkstemp(prefix=".vservo-sim-probe-", dir=folder)
    except OSError as exc:
        raise OutputPathError(f"{what}: {folder} is not writable ({exc.strerror or exc})") from exc
    os.close(fd)
    os.unlink(probe)


def check_out_dir(out: str | os.PathLike, what: str = "--out") -> Path:
    """The folder ``out``, created and known writable.

    Raises:
        OutputPathError: empty, a file, under a file, or not writable (the message names ``what``).
    """
    if not str(out).strip():
        raise OutputPathError(f"{what}: expected a folder, got an empty path")
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise OutputPathError(f"{what}: {path} exists and is not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputPathError(f"{what}: cannot create the folder {path} ({exc.strerror or exc})") from exc
    _probe_writable(path, what)
    return path


def check_file_path(file: str | os.PathLike, what: str, suffix: str | None = None) -> Path:
    """A file path whose folder exists (created) and is writable; the file itself may not be a folder.

    Raises:
        OutputPathError: empty, a folder, a folder part that is a file, not writable, or the wrong suffix.
    """
    if not str(file).strip():
        raise OutputPathError(f"{what}: expected a file path, got an empty path")
    path = Path(file)
    if path.is_dir() or str(file).endswith(os.sep):
        raise OutputPathError(f"{what}: {path} is a folder; give a file path (e.g. {path / ('run' + (suffix or ''))})")
    if suffix is not None and path.suffix != suffix:
        raise OutputPathError(f"{what}: expected a {suffix} file, got {path}")
    check_out_dir(path.parent if str(path.parent) else Path("."), f"{what} (its folder)")
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputPathError(f"{what}: {path} exists and is not writable")
    return path


class OutputLock:
    """An exclusive lock on a folder's ``.vservo-sim.lock`` while a run writes there.

    Raises:
        OutputPathError: another process holds it (the message gives its pid).
    """

    def __init__(self, folder: Path, what: str = "--out") -> None:
        self.path = Path(folder) / LOCK
        self._fd: int | None = None
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = os.read(fd, 32).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise OutputPathError(
                f"{what}: {folder} is in use by another vservo-sim run (pid {owner}); wait for it or choose "
                "another folder"
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> OutputLock:
        return self

    def __exit__(self, *exc) -> None:
        self.release()


def remove_stale(folder: Path) -> None:
    """Remove a previous run's summary and trace (called with the lock held, before the run starts)."""
    for name in (SUMMARY, TRACE):
        try:
            (folder / name).unlink()
        except FileNotFoundError:
            pass


def strict_json(obj: Any, missing: dict[str, str] | None = None, path: str = "") -> Any:
    """``obj`` with every non-finite float replaced by ``None``; ``missing[path] = why`` for each one."""
    if isinstance(obj, float) and not math.isfinite(obj):
        if missing is not None:
            missing.setdefault(path, f"not a finite number ({obj})")
        return None
    if isinstance(obj, dict):
        return {k: strict_json(v, missing, f"{path}.{k}" if path else str(k)) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [strict_json(v, missing, f"{path}[{i}]") for i, v in enumerate(obj)]
    if hasattr(obj, "item") and callable(obj.item) and getattr(obj, "ndim", 1) == 0:  # numpy scalars
        return strict_json(obj.item(), missing, path)
    return obj


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _atomic_write(path: Path, write) -> None:
    """``write(fh)`` into a temporary file beside ``path``, then renamed onto it: ``path`` is either its old
    self or whole. An OSError (a full disk) is an :class:`OutputWriteError` naming ``path``."""
    try:
        _write_then_rename(path, write)
    except OSError as exc:
        raise OutputWriteError(f"cannot write {path}: {exc.strerror or exc}") from exc


def _write_then_rename(path: Path, write) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp's 0600 would make the outputs private
        with os.fdopen(fd, "w", newline="") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def write_json(summary: dict[str, Any], path: str | os.PathLike) -> Path:
    """Write ``summary`` as strict JSON, atomically; non-finite numbers become null, explained in ``missing``."""
    path = Path(path)
    missing = dict(summary.get("missing") or {})
    clean = strict_json({k: v for k, v in summary.items() if k != "missing"}, missing)
    if missing:
        clean["missing"] = missing
    text = json.dumps(clean, indent=2, allow_nan=False) + "\n"
    _atomic_write(path, lambda fh: fh.write(text))
    return path


def write_trace(result: RunResult, path: Path) -> Path:
    """``trace.csv``: one row per whole period (docs/scenarios.md lists the columns); a phased run adds the
    ``phase`` column (the phase's name) and leaves empty the errors of the features its phase does not use."""
    k = result.error.shape[1]
    header = ["iter", "t", *[f"e_{i}" for i in range(k)], "error_norm", *DOF_NAMES]
    header += ["tx", "ty", "tz", "tux", "tuy", "tuz", "limited"]
    phased = result.phase is not None
    if phased:
        header.append("phase")
    pose = result.cMo_tu()

    def num(x) -> str:  # a NaN (a feature its phase does not use, a joint-space period) is an empty cell
        x = float(x)
        return repr(x) if math.isfinite(x) else ""

    def write(fh) -> None:
        w = csv.writer(fh)
        w.writerow(header)
        for i in range(len(result.iters)):
            row = [int(result.iters[i]), repr(float(result.t[i]))]
            row += [num(x) for x in result.error[i]]
            row.append(num(result.error_norm[i]))
            row += [repr(float(x)) for x in result.T_S[i]]
            row += [repr(float(x)) for x in pose[i]]
            row.append(int(result.limited[i]))
            if phased:
                row.append(result.phase_names[int(result.phase[i])])
            w.writerow(row)

    _atomic_write(path, write)
    return path


def write_outputs(result: RunResult, out: str | os.PathLike) -> tuple[Path, Path]:
    """Write ``summary.json`` and ``trace.csv`` into ``out`` (created), each atomically; the trace first, so a
    summary is never beside an older trace."""
    out = check_out_dir(out)
    tr = write_trace(result, out / TRACE)
    js = write_json(result.summary, out / SUMMARY)
    return js, tr
