"""The files vservo-sim writes, created one way: never through a link, each whole or absent.

The lowest module of the package beside :mod:`.errors` (the run's outputs in :mod:`.app.outputs`, the report in
:mod:`.report`, the recording and the sweep all write through it):

- :func:`check_out_dir` / :func:`check_file_path` find, before anything runs and without changing anything on
  disk, an empty argument, a file where a folder is expected (or the reverse) and a place that cannot be
  written (they try it, and remove what they tried);
- :func:`check_slot` refuses a path where a file of ours should be that holds anything but a regular file: a
  symbolic link (it is never followed), a folder, a FIFO or a device;
- :func:`atomic_write` writes into a new temporary file in the target folder (``mkstemp``: ``O_CREAT | O_EXCL``,
  so never through a link) and renames it onto the target: the target is its old self or whole;
- :func:`open_new` opens a file of ours without following a link (``O_NOFOLLOW``), and only a regular file;
- :func:`strict_json` / :func:`json_text`: plain JSON values, a number that is missing or not finite ``null``
  (and ``missing[key]`` says why).
"""

from __future__ import annotations

import errno
import fcntl
import json
import math
import os
import stat
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path, PurePath
from typing import IO, Any

from .errors import OutputPathError, OutputWriteError

__all__ = [
    "SUMMARY_FILE",
    "TRACE_FILE",
    "TRACE_PARQUET",
    "FIGURE_FILE",
    "FIGURE_FORMATS",
    "figure_file",
    "LOCK_FILE",
    "OutputLock",
    "check_out_dir",
    "make_out_dir",
    "check_file_path",
    "check_slot",
    "file_kind",
    "atomic_write",
    "atomic_write_all",
    "write_text",
    "open_new",
    "temporary_beside",
    "strict_json",
    "json_text",
]

#: A run's summary (``--out``, ``--report``): strict JSON.
SUMMARY_FILE = "summary.json"
#: A run's trace (``--out``): one row per period.
TRACE_FILE = "trace.csv"
#: The same trace as Parquet (``run --trace-format parquet``).
TRACE_PARQUET = "trace.parquet"
#: A report's figure (``--report``), as PNG; ``--format pdf|svg`` writes ``figure.pdf`` / ``figure.svg``.
FIGURE_FILE = "figure.png"
#: The formats a figure is written in (``run``, ``replay``, ``sweep``: ``--format``), the first the default.
FIGURE_FORMATS = ("png", "pdf", "svg")


def figure_file(stem: str, fmt: str = "png") -> str:
    """The file name of figure ``stem`` in format ``fmt`` (one of :data:`FIGURE_FORMATS`)."""
    if fmt not in FIGURE_FORMATS:
        raise ValueError(f"no figure format {fmt!r} (expected one of {', '.join(FIGURE_FORMATS)})")
    return f"{stem}.{fmt}"
#: The lock a run holds on its ``--out`` folder (it holds the owner's pid).
LOCK_FILE = ".vservo-sim.lock"


def _why(exc: OSError) -> str:
    return exc.strerror or str(exc)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def file_kind(mode: int) -> str:
    """What an ``st_mode`` is, in words ('a symbolic link', 'a folder', 'a FIFO', ...)."""
    if stat.S_ISLNK(mode):
        return "a symbolic link"
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISSOCK(mode):
        return "a socket"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    return "not a regular file"


def check_slot(path: Path, what: str, error: type[OutputPathError] = OutputPathError) -> None:
    """``path`` is absent or a regular file (not a link to one): vservo-sim may write it.

    Raises:
        OutputPathError: a symbolic link, folder, FIFO, socket or device is there (raised as ``error``).
    """
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    except OSError as exc:
        raise error(f"{what}: cannot examine {path} ({_why(exc)})") from exc
    if not stat.S_ISREG(mode):
        raise error(
            f"{what}: {path} is {file_kind(mode)}, where vservo-sim writes a file of its own (it never writes through "
            "a link): remove it or choose another place"
        )


def _probe_writable(folder: Path, what: str) -> None:
    try:
        fd, probe = tempfile.mkstemp(prefix=".vservo-sim-probe-", dir=folder)
    except OSError as exc:
        raise OutputPathError(f"{what}: {folder} is not writable ({_why(exc)})") from exc
    os.close(fd)
    os.unlink(probe)


def _missing_parents(path: Path) -> list[Path]:
    """``path`` and its ancestors that do not exist yet, the deepest first."""
    out = []
    p = path
    while not os.path.lexists(p) and p != p.parent:
        out.append(p)
        p = p.parent
    return out


def check_out_dir(out: str | os.PathLike, what: str = "--out", *, create: bool = True) -> Path:
    """The folder ``out``, created (when ``create``) and known writable. Without ``create`` nothing is left
    changed on disk: a folder made to try it is removed again, and :func:`make_out_dir` makes it when the run
    starts.

    Raises:
        OutputPathError: empty, a file, under a file, or not writable (the message names ``what``).
    """
    if not str(out).strip():
        raise OutputPathError(f"{what}: expected a folder, got an empty path")
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise OutputPathError(f"{what}: {path} exists and is not a folder")
    created = [] if create else _missing_parents(path)
    try:
        make_out_dir(path, what)
        _probe_writable(path, what)
    finally:
        for p in created:  # the deepest first
            try:
                p.rmdir()
            except OSError:
                break
    return path


def make_out_dir(path: Path, what: str = "--out") -> Path:
    """Create the folder ``path`` (and its parents).

    Raises:
        OutputPathError: it cannot be created.
    """
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputPathError(f"{what}: cannot create the folder {path} ({_why(exc)})") from exc
    return path


def check_file_path(
    file: str | os.PathLike, what: str, suffix: str | None = None, *, create: bool = True
) -> Path:
    """A file path whose folder is created (when ``create``; else known creatable, and nothing is left changed
    on disk) and writable, where a regular file (or nothing) is.

    Raises:
        OutputPathError: empty, a folder, a link or anything but a regular file, a folder part that is a file,
            not writable, or the wrong suffix.
    """
    if not str(file).strip():
        raise OutputPathError(f"{what}: expected a file path, got an empty path")
    path = Path(file)
    if (path.is_dir() and not path.is_symlink()) or str(file).endswith(os.sep):
        raise OutputPathError(f"{what}: {path} is a folder; give a file path (e.g. {path / ('run' + (suffix or ''))})")
    if suffix is not None and path.suffix != suffix:
        raise OutputPathError(f"{what}: expected a {suffix} file, got {path}")
    check_out_dir(path.parent if str(path.parent) else Path("."), f"{what} (its folder)", create=create)
    check_slot(path, what)
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputPathError(f"{what}: {path} exists and is not writable")
    return path


def temporary_beside(path: Path, suffix: str = ".tmp") -> Path:
    """A new empty file in ``path``'s folder (created with ``O_EXCL``: never a link), readable as the umask
    allows; the caller renames it onto ``path`` or removes it."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix, dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp's 0600 would make the file private
    finally:
        os.close(fd)
    return Path(tmp)


def atomic_write(path: Path, write: Callable[[Path], None], what: str = "") -> Path:
    """``write(tmp)`` fills a new temporary file beside ``path``, which is then renamed onto ``path``:
    ``path`` is its old self or whole, and a link or folder at ``path`` is refused, never followed.

    Raises:
        OutputWriteError: a link or anything but a regular file at ``path``, or an OSError (a full disk); the
            message names ``path`` and the reason. Nothing is left half written.
    """
    atomic_write_all({path: write}, what)
    return path


def atomic_write_all(writes: Mapping[Path, Callable[[Path], None]], what: str = "") -> None:
    """:func:`atomic_write` of several files as one: every file is filled first, then all are renamed into
    place in order; when a fill or a rename fails (or an interruption arrives), the files already renamed are
    removed again, so that the group is whole or absent.

    Raises:
        OutputWriteError: see :func:`atomic_write` (the message names the file that failed).
    """
    where = f"{what}: " if what else ""
    for path in writes:
        check_slot(path, what or str(path), OutputWriteError)
    tmps: dict[Path, Path] = {}
    placed: list[Path] = []
    path = next(iter(writes), None)
    try:
        for path, write in writes.items():
            tmps[path] = temporary_beside(path)
            write(tmps[path])
            fd = os.open(tmps[path], os.O_RDONLY | os.O_NOFOLLOW)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        for path in writes:
            check_slot(path, what or str(path), OutputWriteError)
            os.replace(tmps.pop(path), path)  # a rename replaces a link planted meanwhile, never writes through it
            placed.append(path)
    except BaseException as exc:
        for p in tmps.values():
            p.unlink(missing_ok=True)
        if len(writes) > 1:
            for p in placed:
                p.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise OutputWriteError(f"{where}cannot write {path}: {_why(exc)}") from exc
        raise


def write_text(path: Path, text: str, what: str = "", newline: str | None = None) -> Path:
    """:func:`atomic_write` of ``text`` (UTF-8)."""

    def fill(tmp: Path) -> None:
        with open_new(tmp, "w", newline=newline) as fh:
            fh.write(text)

    return atomic_write(path, fill, what)


def open_new(path: Path, mode: str = "w", newline: str | None = None) -> IO:
    """Open ``path`` for writing without following a link; only a regular file (created when absent).

    Raises:
        OSError: ``path`` is a link (``ELOOP``) or not a regular file (``EINVAL``).
    """
    flags = os.O_WRONLY | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC
    fd = os.open(path, flags, 0o666)
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise OSError(22, f"{path} is not a regular file")
        os.set_blocking(fd, True)
        os.ftruncate(fd, 0)
        return os.fdopen(fd, mode, newline=newline)
    except BaseException:
        os.close(fd)
        raise


def strict_json(obj: Any, missing: dict[str, str] | None = None, where: str = "") -> Any:
    """``obj`` as plain JSON values: numpy scalars and arrays, tuples and paths converted, every number that
    is not finite ``None`` (``missing[where] = why`` for each one, when ``missing`` is given).

    Raises:
        TypeError: a value that has no JSON form (an object, a set); the message names where it is.
    """
    if isinstance(obj, Mapping):
        return {str(k): strict_json(v, missing, f"{where}.{k}" if where else str(k)) for k, v in obj.items()}
    if isinstance(obj, list | tuple) or (hasattr(obj, "tolist") and getattr(obj, "ndim", 0) > 0):
        return [strict_json(v, missing, f"{where}[{i}]") for i, v in enumerate(obj)]
    if hasattr(obj, "item") and callable(obj.item) and getattr(obj, "ndim", 1) == 0:  # numpy scalars
        return strict_json(obj.item(), missing, where)
    if isinstance(obj, bool) or obj is None or isinstance(obj, str | int):
        return obj
    if isinstance(obj, float):
        if math.isfinite(obj):
            return obj
        if missing is not None:
            missing.setdefault(where, f"not a finite number ({obj})")
        return None
    if isinstance(obj, PurePath):
        return str(obj)
    raise TypeError(f"{where or 'the document'} is a {type(obj).__name__}, which has no JSON form")


def json_text(doc: Mapping[str, Any], *, explain_missing: bool = False, where: str = "") -> str:
    """``doc`` as strict JSON text, indented (:func:`strict_json`). With ``explain_missing``, a number that is
    not finite is also named, with why, under the document's ``missing`` key (merged with the one it has).
    ``where`` prefixes the key paths that an error names.

    Raises:
        TypeError: ``doc`` is not a mapping, or holds a value with no JSON form.
    """
    if not isinstance(doc, Mapping):
        raise TypeError(f"expected a mapping, got a {type(doc).__name__}")
    if not explain_missing:
        return json.dumps(strict_json(doc, where=where), indent=2, allow_nan=False)
    missing = dict(doc.get("missing") or {})
    clean = strict_json({k: v for k, v in doc.items() if k != "missing"}, missing, where)
    if missing:
        clean["missing"] = missing
    return json.dumps(clean, indent=2, allow_nan=False)


class OutputLock:
    """An exclusive lock on a folder's ``.vservo-sim.lock`` while a run writes there.

    Raises:
        OutputPathError: another process holds it (the message gives its pid), or the lock's place holds a
            link or anything but a regular file.
    """

    def __init__(self, folder: Path, what: str = "--out") -> None:
        self.path = Path(folder) / LOCK_FILE
        self._fd: int | None = None
        fd = self._open(self.path, what, os.O_RDWR | os.O_CREAT)
        self._take(fd, folder, what)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd

    @staticmethod
    def _open(path: Path, what: str, flags: int) -> int:
        check_slot(path, what)
        try:
            fd = os.open(path, flags | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise OutputPathError(f"{what}: {path} is a symbolic link; vservo-sim never writes through one: "
                                      "remove it") from exc
            raise OutputPathError(f"{what}: cannot open the lock {path} ({exc.strerror or exc})") from exc
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            check_slot(path, what)
            raise OutputPathError(f"{what}: {path} is not a regular file: remove it")
        return fd

    @staticmethod
    def _take(fd: int, folder: Path, what: str) -> None:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(fd)
            raise OutputPathError(
                f"{what}: {folder} is in use by another vservo-sim run (pid {owner}); wait for it or choose "
                "another folder"
            ) from None

    @classmethod
    def check(cls, folder: Path, what: str = "--out") -> None:
        """Refuse at once a folder another run holds, without creating anything (the lock is taken later)."""
        path = Path(folder) / LOCK_FILE
        check_slot(path, what)
        if not path.is_file():
            return
        fd = cls._open(path, what, os.O_RDONLY)
        cls._take(fd, folder, what)
        os.close(fd)

    def release(self) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> OutputLock:
        return self

    def __exit__(self, *exc) -> None:
        self.release()
