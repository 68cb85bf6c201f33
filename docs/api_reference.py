"""Build the API reference from the docstrings (pdoc): ``python docs/api_reference.py [OUT_DIR]``.

Every module of the package is documented: pdoc follows ``__all__``, which leaves out the submodules of a package
that defines one, so those are named here (and only those: a module named twice is a warning). Docstrings are
read as Google style (``Args:``, ``Raises:``). Any warning while the reference is built (a docstring pdoc
cannot read, a module that fails to import) is an error: the command lists each one and exits 1. ``make docs``
runs it into ``out/api`` (not committed).

One warning is known and let through (:data:`ALLOWED`): the robots' tables of the scenario schema are fields of
a pydantic model made by ``create_model`` from the robot table, whose source pdoc cannot read.
"""

from __future__ import annotations

import importlib
import pkgutil
import re
import sys
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = ROOT / "out" / "api"
#: Warnings let through: pdoc cannot find the source of a field made by pydantic's ``create_model``.
ALLOWED = re.compile(r"Cannot determine where vservo_sim\.scenario\.schema\.(models\.)?(ScenarioFile|_RobotSections)"
                     r"\.(arm|cart) is taken from")


def modules() -> list[str]:
    """The package, and each module that pdoc would not reach from its parent (a parent with an ``__all__``
    that does not name it)."""
    import vservo_sim

    names = ["vservo_sim"]
    for m in sorted(pkgutil.walk_packages(vservo_sim.__path__, "vservo_sim."), key=lambda m: m.name):
        parent, _, child = m.name.rpartition(".")
        listed = getattr(importlib.import_module(parent), "__all__", None)
        if listed is not None and child not in listed:
            names.append(m.name)
    return names


def build(out: Path) -> list[str]:
    """Write the reference into ``out``; the warnings raised meanwhile, as lines."""
    import pdoc
    import pdoc.render

    pdoc.render.configure(docformat="google", footer_text="vservo-sim", show_source=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        pdoc.pdoc(*modules(), output_directory=out)
    return [f"{w.category.__name__}: {w.message}" for w in caught if not ALLOWED.search(str(w.message))]


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else DEFAULT_OUT
    problems = build(out)
    for line in problems:
        print(f"api reference: {line}", file=sys.stderr)
    if problems:
        print(f"api reference: {len(problems)} warning(s): fix the docstrings", file=sys.stderr)
        return 1
    print(f"api reference: {out / 'index.html'}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
