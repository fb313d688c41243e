"""How an optional command-line value shows in ``--help``: ``--out DIR``, not tyro's ``--out {None}|STR
... (default: None)``; the field's docstring says what leaving it out means."""

from __future__ import annotations

import functools
import inspect
import re

import tyro
import tyro._docstrings

__all__ = ["description", "optional"]


def _joined(doc: str) -> str:
    """A docstring dedented, its wrapped lines joined; a blank line, a list item or an indented line still breaks."""
    lines: list[str] = []
    for line in inspect.cleandoc(doc).split("\n"):
        if lines and lines[-1] and line and not line[0].isspace() and not re.match(r"[-*]\s|\d+\.\s", line):
            lines[-1] += " " + line
        else:
            lines.append(line)
    return "\n".join(lines)


@functools.cache
def _field_docstrings(obj: object, _parse=tyro._docstrings.parse_docstring_from_object) -> dict[str, str]:
    return {name: _joined(doc) for name, doc in _parse(obj).items()}


# tyro 1.0 joins a field docstring's lines before it dedents them and keeps every break before a line that
# does not start with a letter, so help breaks mid-sentence; it is given the docstrings already joined.
tyro._docstrings.parse_docstring_from_object = _field_docstrings


def description(doc: str | None) -> str:
    """A command module's docstring as its ``--help`` text: reST roles and double backquotes taken off
    (tyro prints them as they are); examples stay one per line by being indented."""
    text = re.sub(r":[a-z]+:`~?(?:[\w.]*\.)?(\w+)`", r"\1", doc or "")
    return text.replace("``", "")


def optional(metavar: str) -> object:
    """The marker of an optional field: ``out: Annotated[str | None, optional("DIR")] = None``."""
    return tyro.conf.arg(metavar=metavar, help_behavior_hint="")
