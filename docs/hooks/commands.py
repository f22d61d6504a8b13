"""MkDocs hook: the command reference, generated at build time from the Typer app.

``docs/commands.md`` holds the marker ``<!-- commands -->``; it is replaced by the Markdown
that typer's own generator (``typer lift_bench.cli utils docs``, i.e.
``typer.cli.get_docs_for_click``) writes for the ``liftbench`` app, so the page says what
``liftbench --help`` and ``liftbench COMMAND --help`` say and cannot drift from them.
Nothing generated is kept in git.
"""

from __future__ import annotations

import re

import typer
from mkdocs.exceptions import PluginError
from typer.cli import get_docs_for_click

MARKER = "<!-- commands -->"


def _click_group():
    """The click group ``liftbench`` runs: the app's, with the value names ``--help`` shows
    (``lift_bench.cli.command()`` sets them; without it, typer's own)."""
    import lift_bench.cli as cli
    from lift_bench.cli import app

    command = getattr(cli, "command", None)
    return command() if callable(command) else typer.main.get_command(app)


def _escape(text: str) -> str:
    """Help text as Markdown text: ``<out>`` is not an HTML tag, ``*`` and ``_`` no emphasis."""
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace("*", r"\*").replace("_", r"\_")


def _as_markdown(generated: str) -> str:
    """typer's Markdown with the help texts escaped (code blocks and code spans as they are)
    and its headings one level down, under the page's title."""
    out, fenced = [], False
    for line in generated.splitlines():
        if line.startswith("```"):
            fenced = not fenced
            out.append(line)
        elif fenced or not line.strip():
            out.append(line)
        elif line.startswith("#"):
            out.append("#" + line)
        else:
            item = re.match(r"(\* `[^`]*`)(: )?(.*)", line)
            if item:
                out.append(item.group(1) + (item.group(2) or "") + _escape(item.group(3)))
            elif line.startswith("**") and line.endswith("**:"):
                out.append(line)
            else:
                out.append(_escape(line))
    return "\n".join(out) + "\n"


def reference() -> str:
    group = _click_group()
    ctx = typer.Context(group, info_name="liftbench")
    return _as_markdown(get_docs_for_click(obj=group, ctx=ctx, name="liftbench"))


def on_page_markdown(markdown, page, config, files):
    if page.file.src_uri != "commands.md":
        return markdown
    if MARKER not in markdown:
        raise PluginError(f"docs/commands.md: the marker {MARKER} is missing")
    return markdown.replace(MARKER, reference())
