"""Shared tail of the benchmark scripts: print the results and optionally save them."""

from __future__ import annotations

import json
import platform


def machine() -> str:
    """A short description of this machine."""
    return f"{platform.node()} {platform.machine()}"


def emit(results: dict, out: str | None) -> None:
    """Print ``results`` as JSON and write them atomically to ``out`` when given."""
    text = json.dumps(results, indent=2)
    print(text)
    if out:
        from recordings.atomic import write_text_atomic

        write_text_atomic(out, text + "\n")
