"""What each subcommand's ``--help`` says besides its arguments: a one-line purpose, examples, the exit statuses
and the docs page. The arguments' own help stands beside each argument (:mod:`vservo_sim.app.cli`,
:func:`vservo_sim.app.commands.sweep.add_arguments`).

Two parts are derived when the help is shown, not written here: the sweep's parameters with their units, from
:data:`vservo_sim.sweep.spec.PARAMS`, and which run statuses exit 0 and 1, from
:data:`vservo_sim.app.commands.run.EXIT_CODES` (imported then, so that parsing a command line stays cheap).
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass

__all__ = ["CommandHelp", "COMMANDS", "epilog", "MAIN_EPILOG"]

#: Where the docs pages are (the docs/ folder of the source repository; they are not installed).
DOCS_WHERE = "in the source repository"


@dataclass(frozen=True)
class CommandHelp:
    """The texts of one subcommand's help: ``purpose`` (one line), ``examples`` (comment, command line), its exit
    statuses (status, meaning) and its ``docs`` page (a path in the repository, and what to read there)."""

    purpose: str
    examples: tuple[tuple[str, str], ...]
    exits: tuple[tuple[str, str], ...]
    docs: tuple[str, str]


_BAD_ARGS = "2", "bad input (an unknown option, a missing argument): one line naming it"
_STOPPED = "130 / 143", "interrupted by SIGINT / SIGTERM"
_CLOSED = "141", "the reader of the output went away (vservo-sim ... | head)"

COMMANDS: dict[str, CommandHelp] = {
    "run": CommandHelp(
        purpose="run a scenario: servo to its desired features on its rendered robot, or on the ideal camera",
        examples=(
            ("the task of the paper's section 5.1 on the rendered UR5 (5000 periods, a minute or two)",
             "vservo-sim run cylinder"),
            ("the free-flying camera with exact features; summary.json and trace.csv in out/c",
             "vservo-sim run cylinder --ideal --out out/c"),
            ("recorded for Rerun, and the paper's figure drawn from the recording",
             "vservo-sim run sphere --rrd out/sphere.rrd --report out/sphere"),
        ),
        exits=(),  # from EXIT_CODES, see _run_exits
        docs=("docs/scenarios.md", "the scenario files; README.md, 'The command line': what run writes"),
    ),
    "list": CommandHelp(
        purpose="list the shipped scenarios, one line each: name and description",
        examples=(("every shipped scenario", "vservo-sim list"),
                  ("the names only", "vservo-sim list | cut -d' ' -f1")),
        exits=(("0", "the list was printed"), _BAD_ARGS, _CLOSED, _STOPPED),
        docs=("docs/scenarios.md", "what a scenario file holds"),
    ),
    "schema": CommandHelp(
        purpose="print the JSON Schema of scenario files (for editors), or the key table of docs/scenarios.md",
        examples=(("the schema, for an editor's TOML or JSON support", "vservo-sim schema > scenario.schema.json"),
                  ("the key reference as a Markdown table", "vservo-sim schema --markdown"),
                  ("rewrite that table in the docs, between its markers", "vservo-sim schema --update-docs "
                   "docs/scenarios.md")),
        exits=(("0", "printed, or FILE updated (or already up to date)"),
               ("2", "bad input: FILE unreadable or without its schema markers, an unknown option"),
               _CLOSED, _STOPPED),
        docs=("docs/scenarios.md", "the keys of scenario files"),
    ),
    "linkage": CommandHelp(
        purpose="the virtual linkage of a scenario's features or a canonical example: Ker L, its class and screws",
        examples=(("which motions the cylinder's features leave free (L at s_d)", "vservo-sim linkage cylinder"),
                  ("the library of canonical tasks (the paper's section 3.2)", "vservo-sim linkage --examples"),
                  ("a canonical example, as JSON", "vservo-sim linkage example:three-lines --json")),
        exits=(("0", "the report was printed"),
               ("2", "bad input: no such scenario or example, an invalid scenario file, an unknown option"),
               _CLOSED, _STOPPED),
        docs=("docs/design.md", "the layers: linkage/, the paper's section 3"),
    ),
    "replay": CommandHelp(
        purpose="what a recording (.rrd) holds and whether it is complete; its figure; or the Rerun viewer",
        examples=(("the summary of a recording, headless", "vservo-sim replay out/sphere.rrd"),
                  ("the paper's figure and summary.json, from the recording alone",
                   "vservo-sim replay out/sphere.rrd --report out/sphere-report"),
                  ("open the Rerun viewer (needs a display)", "vservo-sim replay out/sphere.rrd --viewer")),
        exits=(("0", "a complete recording (whatever the run's status); --viewer: the viewer's status"),
               ("1", "an incomplete recording: a line says why and up to which iteration it holds data"),
               ("2", "bad input: no such file, not a recording, --viewer without a display, an unknown option"),
               ("130 / 143", "interrupted by SIGINT / SIGTERM: no report was written")),
        docs=("docs/design.md", "'The recording, out of the loop'"),
    ),
    "sweep": CommandHelp(
        purpose="a convergence-domain sweep: many batched ideal runs (or rendered ones) of a scenario, as a table",
        examples=(("10,000 starts rolled about the optical axis: the rigid task's domain",
                   "vservo-sim sweep rigid --samples roll_deg=-180:180 --count 10000 --out out/sweep"),
                  ("a 9 x 9 grid of start directions with the current L",
                   "vservo-sim sweep rigid --grid azimuth_deg=-40:40:9 --grid elevation_deg=-40:40:9 "
                   "--set task.interaction=current"),
                  ("finish a sweep that was interrupted", "vservo-sim sweep rigid --samples roll_deg=-180:180 "
                   "--count 10000 --out out/sweep --resume")),
        exits=(("0", "the sweep finished (a run that fails is a row of the table, not an error)"),
               ("1", "an output could not be written (a full disk)"),
               ("2", "bad input: a scenario, a parameter or range, an --out holding another sweep, an option"),
               ("130 / 143", "interrupted by SIGINT / SIGTERM: the finished chunks are kept; --resume goes on")),
        docs=("docs/sweep.md", "the parameters, the backends, the table"),
    ),
}

#: The epilog of ``vservo-sim --help``.
MAIN_EPILOG = ("Each command's --help gives its arguments, examples and exit statuses.\n"
               f"docs: README.md and docs/ {DOCS_WHERE}")


def _run_exits() -> tuple[tuple[str, str], ...]:
    from .commands.run import EXIT_CODES

    ok = ", ".join(s for s, c in EXIT_CODES.items() if c == 0)
    failed = ", ".join(s for s, c in EXIT_CODES.items() if c == 1)
    return (
        ("0", f"the run ended as its scenario says: {ok}"),
        ("1", f"the run failed: {failed}; or an output was lost after the run ran (a full disk: named)"),
        ("2", "bad input (a scenario, a scene, a path, an option): one line; nothing was run or written"),
        ("130 / 143", "interrupted by SIGINT / SIGTERM: the summary, the trace of the whole periods and a "
                      "complete recording are written"),
    )


def _sweep_parameters() -> str:
    from ..sweep.spec import PARAMS

    return "parameters (NAME of --grid and --samples):\n" + "\n".join(
        textwrap.fill(p.describe(), 100, initial_indent="  ", subsequent_indent="      ") for p in PARAMS.values())


def epilog(command: str) -> str:
    """The text after the arguments in ``vservo-sim COMMAND --help``."""
    h = COMMANDS[command]
    parts = []
    if command == "sweep":
        parts.append(_sweep_parameters())
    parts.append("examples:\n" + "\n".join(f"  # {comment}\n  {line}" for comment, line in h.examples))
    exits = _run_exits() if command == "run" else h.exits
    width = max(len(code) for code, _ in exits)
    parts.append("exit status:\n" + "\n".join(
        textwrap.fill(text, 100, initial_indent=f"  {code:<{width}}  ", subsequent_indent=" " * (width + 4))
        for code, text in exits))
    parts.append(textwrap.fill(f"docs: {h.docs[0]} {DOCS_WHERE} ({h.docs[1]})", 100, subsequent_indent="  "))
    return "\n\n".join(parts)
