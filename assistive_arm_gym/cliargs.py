"""How an optional command-line value shows in ``--help``: ``--out DIR``, not tyro's ``--out {None}|STR
... (default: None)``; the field's docstring says what leaving it out means."""

from __future__ import annotations

import re

import tyro

__all__ = ["description", "optional"]


def description(doc: str | None) -> str:
    """A command module's docstring as its ``--help`` text: reST roles and double backquotes taken off
    (tyro prints them as they are); examples stay one per line by being indented."""
    text = re.sub(r":[a-z]+:`~?(?:[\w.]*\.)?(\w+)`", r"\1", doc or "")
    return text.replace("``", "")


def optional(metavar: str) -> object:
    """The marker of an optional field: ``out: Annotated[str | None, optional("DIR")] = None``."""
    return tyro.conf.arg(metavar=metavar, help_behavior_hint="")
