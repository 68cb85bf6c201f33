"""The README names everything a new user can reach: every shipped scenario, every make target and every
command; and it does not rely on its images (a package index page cannot show a relative image)."""

from __future__ import annotations

import re
from pathlib import Path

from vservo_sim.app.helptext import COMMANDS
from vservo_sim.scenario.scenario import list_scenarios

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _table_rows(heading: str) -> list[list[str]]:
    """The rows (cells) of the first table after ``heading``."""
    after = README[README.index(heading):]
    rows = re.findall(r"^\|(.+)\|$", after[after.index("\n|"):].split("\n\n")[0], flags=re.M)
    return [[c.strip() for c in r.split("|")] for r in rows[2:]]


def test_every_shipped_scenario_is_in_the_readme_table():
    listed = [row[0].strip("`") for row in _table_rows("The shipped scenarios")]
    assert sorted(listed) == [name for name, _ in list_scenarios()]


def test_every_make_target_is_in_the_readme_with_what_it_writes():
    makefile = (ROOT / "Makefile").read_text()
    targets = sorted(set(re.findall(r"^([a-z][\w-]*):", makefile, flags=re.M)))
    rows = {row[0].strip("`"): row for row in _table_rows("## Make targets")}
    assert sorted(rows) == [f"make {t}" for t in targets]
    assert all(len(row) == 3 and row[1] and row[2] for row in rows.values())


def test_every_command_is_in_the_readme():
    for command in COMMANDS:
        assert f"vservo-sim {command}" in README, command


def test_each_image_has_its_content_said_in_words():
    for alt in re.findall(r"!\[([^\]]*)\]\(([^)]+)\)", README):
        assert len(alt[0].split()) >= 5, f"{alt[1]}: the alternative text says too little"
