"""The ``vservo-sim`` command: ``run``, ``list``, ``schema``, ``linkage``, ``replay``, ``sweep``.

Each subcommand lives in its own module of :mod:`vservo_sim.app.commands`; this file parses arguments and maps
the library's errors to exit statuses:
:class:`vservo_sim.errors.OutputWriteError` (an output lost after the run ran: a full disk) prints one line
and exits 1; :class:`vservo_sim.errors.InputError` (bad input: a scenario file, a name, a path) prints one
line naming the problem and exits 2. Anything else is a bug and shows its traceback.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager

from ..errors import InputError, OutputWriteError

__all__ = ["main", "one_line"]

#: The longest error line printed (a value quoted in a message is cut to fit).
MAX_MESSAGE = 400


def one_line(text: str, limit: int = MAX_MESSAGE) -> str:
    """``text`` on one line (its line breaks and runs of blanks become one space), cut to ``limit`` characters."""
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 5].rstrip() + " ..."


class _Parser(argparse.ArgumentParser):
    """argparse, with its errors on one line (``vservo-sim run: error: ...; see vservo-sim run --help``), exit 2.

    A subcommand's parser (``command``) has its purpose as description and :func:`vservo_sim.app.helptext.epilog`
    (examples, exit statuses, docs page) after its arguments, made when the help is shown."""

    def __init__(self, *args, command: str | None = None, **kwargs) -> None:
        super().__init__(*args, formatter_class=argparse.RawDescriptionHelpFormatter, **kwargs)
        self._command = command

    def format_help(self) -> str:
        if self._command is not None and self.epilog is None:
            from .helptext import epilog

            self.epilog = epilog(self._command)
        return super().format_help()

    def error(self, message: str):  # type: ignore[override]
        sys.stderr.write(f"{one_line(f'{self.prog}: error: {message}; see {self.prog} --help')}\n")
        self.exit(2)


def _parser() -> argparse.ArgumentParser:
    from .helptext import MAIN_EPILOG

    p = _Parser(
        prog="vservo-sim",
        description="Visual servoing after Chaumette, Rives and Espiau (1993).",
        epilog=MAIN_EPILOG,
    )
    from .. import __version__

    p.add_argument("--version", action="version", version=f"vservo-sim {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", **_about("run"))
    r.add_argument("scenario", help="a shipped scenario's name (vservo-sim list) or the path of a scenario file")
    r.add_argument("--ideal", action="store_true", help="free-flying camera with exact features (ground truth)")
    r.add_argument("--out", metavar="DIR", help="write summary.json and trace.csv here (default: not written)")
    r.add_argument("--overwrite", action="store_true", help="replace an earlier run's outputs in --out")
    r.add_argument("--rrd", metavar="FILE", help="record the run to this Rerun file (.rrd) (default: no recording)")
    r.add_argument("--report", metavar="DIR", help="write figure.png (the paper's Fig. 6) and summary.json here "
                   "(default: no figure)")
    r.add_argument("--max-iter", type=int, metavar="N",
                   help="override task.stop.max_iterations (default: the scenario's)")
    r.add_argument(
        "--view-every", type=int, metavar="K",
        help="record the image and the drawn features at one period in K (default 8; the series at every period)",
    )  # fmt: skip
    r.add_argument("--quiet", action="store_true", help="no progress display, no summary table")
    _formats(r, trace=True)

    sub.add_parser("list", **_about("list"))

    s = sub.add_parser("schema", **_about("schema"))
    s.add_argument("--markdown", action="store_true", help="print the key reference table of docs/scenarios.md")
    s.add_argument("--update-docs", metavar="FILE", help="rewrite that table in FILE, between its schema markers")

    k = sub.add_parser("linkage", **_about("linkage"))
    k.add_argument("what", nargs="?", help="a scenario name or path, or a canonical example (see --examples)")
    k.add_argument("--json", action="store_true", help="print the report as JSON")
    k.add_argument("--examples", action="store_true", help="list the canonical examples and exit")

    y = sub.add_parser("replay", **_about("replay"))
    y.add_argument("rrd", help="a .rrd file written by `run --rrd`")
    y.add_argument("--viewer", action="store_true", help="open the Rerun viewer (needs a display)")
    y.add_argument("--report", metavar="DIR", help="write summary.json and figure.png (the paper's Fig. 6) here")
    _formats(y)

    from .commands.sweep import add_arguments

    w = sub.add_parser("sweep", **_about("sweep"))
    add_arguments(w)
    _formats(w)
    return p


def _about(command: str) -> dict:
    """A subcommand parser's keywords: its purpose (the line in ``vservo-sim --help`` and its description)."""
    from .helptext import COMMANDS

    purpose = COMMANDS[command].purpose
    return {"help": purpose, "description": purpose[0].upper() + purpose[1:] + ".", "command": command}


def _formats(p: argparse.ArgumentParser, *, trace: bool = False) -> None:
    """``--format`` of the figures a command writes (and ``run``'s ``--trace-format``)."""
    from ..files import FIGURE_FORMATS

    p.add_argument("--format", choices=FIGURE_FORMATS, default="png",
                   help="the figures' format: png (default), or pdf / svg (vector, for papers)")  # fmt: skip
    if trace:
        p.add_argument("--trace-format", choices=("csv", "parquet"), default="csv",
                       help="--out's trace: trace.csv (default) or trace.parquet (the same table)")  # fmt: skip


#: The signals that end a command with the interrupted status (128 + the signal's number).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextmanager
def _held_signals() -> Iterator[list[int]]:
    """Within the block, SIGINT and SIGTERM are only remembered (the list gets their numbers), never raised:
    start-up imports compiled modules whose import code can swallow an exception raised by a signal handler
    (a lost Ctrl-C), or show it as a traceback. A signal the process ignores (``SIG_IGN``) stays ignored; the
    previous handlers are restored on exit."""
    held: list[int] = []
    previous = {}
    main_thread = threading.current_thread() is threading.main_thread()  # elsewhere Python has no handlers
    for s in STOP_SIGNALS if main_thread else ():
        if signal.getsignal(s) is not signal.SIG_IGN:
            previous[s] = signal.signal(s, lambda signum, frame: held.append(signum))
    try:
        yield held
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def _command(args: argparse.Namespace, parser: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    """The function of ``args.command``, imported now (the heavy imports of start-up)."""
    if args.command == "run":
        from .commands.run import cmd_run

        return cmd_run
    if args.command == "list":
        from .commands.list import cmd_list

        return cmd_list
    if args.command == "schema":
        from .commands.schema import cmd_schema

        return cmd_schema
    if args.command == "linkage":
        if args.what is None and not args.examples:
            parser.error("linkage: give a scenario or an example name, or --examples")
        from .commands.linkage import cmd_linkage

        return cmd_linkage
    if args.command == "sweep":
        from .commands.sweep import cmd_sweep

        return cmd_sweep
    if args.command == "replay":
        from .commands.replay import cmd_replay

        return cmd_replay
    parser.error(f"unknown command {args.command!r}")
    raise AssertionError  # parser.error exits


def main(argv: Sequence[str] | None = None) -> int:
    """Parse, import the command's modules with SIGINT and SIGTERM held, then run the command.

    A signal held during start-up ends the command at once with status 128 + its number and one line; from
    then on the command handles signals itself (``run``: the interrupted status, its outputs written), and a
    ``KeyboardInterrupt`` that reaches here is one line and status 130."""
    with _held_signals() as held:
        os.environ.setdefault("RUST_LOG", "error")  # Rerun's reader warns on stderr about cut files: replay says it
        parser = _parser()
        args = parser.parse_args(argv)
        from .process import configure

        configure()  # MUJOCO_GL=egl (before MuJoCo is imported), one OpenCV thread
        command = _command(args, parser)
    if held:
        name = signal.Signals(held[0]).name
        sys.stderr.write(f"vservo-sim: {name} during start-up: nothing was run or written\n")
        return 128 + held[0]
    try:
        return command(args)
    except OutputWriteError as exc:  # the run ran; what it could not write is named
        print(one_line(f"vservo-sim: {exc}"), file=sys.stderr)
        return 1
    except InputError as exc:
        print(one_line(f"vservo-sim: {exc}"), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        sys.stderr.write(f"vservo-sim: {args.command}: interrupted (SIGINT)\n")
        return 128 + signal.SIGINT
    except BrokenPipeError:  # the reader went away (`vservo-sim list | head`): nothing more to say, to anyone
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # so that the interpreter's final flush does not fail again
        return 128 + signal.SIGPIPE


if __name__ == "__main__":
    sys.exit(main())
