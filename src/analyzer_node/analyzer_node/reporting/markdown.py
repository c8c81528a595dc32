"""Markdown for the reports: a section heading, its paragraphs and a table header, in one call."""

from __future__ import annotations


def table_section(title: str, columns: str, *paragraphs: str) -> list[str]:
    """Lines of ``title`` (with its ``#`` marks), each paragraph, and the header of a table whose
    columns are ``columns`` separated by ``|`` (a blank line before, between and after)."""
    names = [c.strip() for c in columns.split("|")]
    out = ["", title, ""]
    for p in paragraphs:
        out += [p, ""]
    return out + ["| " + " | ".join(names) + " |", "|" + "---|" * len(names)]
