"""Every subcommand explains itself: ``vservo-sim COMMAND --help`` has a one-line purpose, help for every argument
(with its default where it has one), two or three examples, the exit statuses and a docs page that exists;
``sweep --help`` lists every sweep parameter with its unit."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from vservo_sim.app.cli import _parser, main
from vservo_sim.app.commands.run import EXIT_CODES
from vservo_sim.sweep.spec import PARAMS

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = sorted(next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction)).choices)


def _help(capsys, *argv: str) -> str:
    with pytest.raises(SystemExit) as stop:
        main([*argv, "--help"])
    assert stop.value.code == 0
    return capsys.readouterr().out


def _sections(text: str) -> dict[str, list[str]]:
    """The help's paragraphs by their heading line (``examples:``, ``exit status:``, ...); ``""``: the first
    paragraph after the usage."""
    paragraphs = [p.splitlines() for p in re.split(r"\n\s*\n", text.strip())]
    out = {"": paragraphs[1]}
    for lines in paragraphs[2:]:
        heading = re.fullmatch(r"([a-z][\w ()\-,]*):", lines[0])  # else a paragraph "name: text" (docs: ...)
        out[heading.group(1) if heading else lines[0].split(":")[0]] = lines[1:] if heading else lines
    return out


def _exits(lines: list[str]) -> dict[str, str]:
    """``exit status:`` lines -> {status: its text} (a status's text may go on over indented lines)."""
    out, code = {}, None
    for line in lines:
        if m := re.match(r"  (\d+(?: / \d+)?)  +(.*)", line):
            code, out[m.group(1)] = m.group(1), m.group(2)
        else:
            out[code] += " " + line.strip()
    return out


def test_the_commands_are_the_six_documented_ones():
    assert set(COMMANDS) >= {"run", "list", "schema", "linkage", "replay", "sweep"}


@pytest.mark.parametrize("command", COMMANDS)
def test_the_help_has_a_purpose_examples_exit_statuses_and_a_docs_page(capsys, command):
    sections = _sections(_help(capsys, command))
    assert len(sections[""]) == 1 and sections[""][0].endswith("."), sections[""]  # the purpose: one line
    examples = [line.strip() for line in sections["examples"] if not line.strip().startswith("#")]
    assert 2 <= len(examples) <= 3 and all(e.startswith(f"vservo-sim {command}") for e in examples), examples
    codes = _exits(sections["exit status"])
    assert {"0", "2", "130 / 143"} <= set(codes) and all(codes.values()), codes
    page = re.match(r"docs: (\S+)", " ".join(sections["docs"])).group(1)
    assert (ROOT / page).is_file(), f"{command} --help names {page}, which does not exist"


@pytest.mark.parametrize("command", COMMANDS)
def test_every_argument_has_help_and_states_its_default(command):
    parser = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction)).choices[command]
    formatter = parser._get_formatter()
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        name = action.option_strings[-1] if action.option_strings else action.dest
        assert action.help and action.help != argparse.SUPPRESS, f"{command} {name}: no help"
        text = formatter._expand_help(action)
        if action.default not in (None, False, [], argparse.SUPPRESS):
            assert str(action.default) in text, f"{command} {name}: the default {action.default!r} is not stated"


def test_the_main_help_lists_each_command_with_its_purpose(capsys):
    text = " ".join(_help(capsys).split())
    for command in COMMANDS:
        parser = next(a for a in _parser()._actions if isinstance(a, argparse._SubParsersAction)).choices[command]
        purpose = parser.description.rstrip(".").lower()
        assert f"{command} {purpose}" in text.lower(), command


def test_sweep_help_lists_every_parameter_with_its_unit(capsys):
    lines = _sections(_help(capsys, "sweep"))["parameters (NAME of --grid and --samples)"]
    listed = {m.group(1): m.group(2) for line in lines if (m := re.match(r"  (\w+)(?: \(([^)]+)\))?: ", line))}
    assert list(listed) == list(PARAMS)
    assert {k: listed[k] for k in ("azimuth_deg", "distance", "roll_deg", "tx", "lambda", "noise_px")} == {
        "azimuth_deg": "deg", "distance": "m", "roll_deg": "deg", "tx": "m", "lambda": "1/s", "noise_px": "px"}
    assert all(listed[n] for n, p in PARAMS.items() if p.kind == "float"), "a number without its unit"


def test_run_help_gives_the_exit_status_of_every_run_status(capsys):
    exits = _exits(_sections(_help(capsys, "run"))["exit status"])
    for status, code in EXIT_CODES.items():
        assert re.search(rf"\b{status}\b", exits[str(code)]), f"{status} (exit {code}) is not under {code}"
