"""``vservo-sim schema``: the JSON Schema of scenario files, or the key table of docs/scenarios.md."""

from __future__ import annotations

import json
import sys
from typing import Any

from ...errors import InputError

__all__ = ["cmd_schema"]


def cmd_schema(args) -> int:
    """``vservo-sim schema [--markdown | --update-docs FILE]``: the JSON Schema of scenario files, the docs' key
    table, or that table rewritten in place in FILE (between its schema markers)."""
    from ...scenario.schema import json_schema, markdown_keys, update_docs

    if args.update_docs:
        try:
            changed = update_docs(args.update_docs)
        except (OSError, ValueError) as exc:
            raise InputError(f"--update-docs: {args.update_docs}: {exc}") from exc
        sys.stdout.write(f"{args.update_docs}: {'updated' if changed else 'already up to date'}\n")
        return 0
    text: Any = markdown_keys() if args.markdown else json.dumps(json_schema(), indent=2) + "\n"
    sys.stdout.write(text)
    return 0
