"""MkDocs hook: the figures in ``results/figures/`` (kept in git beside the results they
show, outside ``docs/``) are published as ``figures/NAME.png`` of the site.

A page links a figure by its path in the repository, relative to the page
(``../results/figures/NAME.png`` from ``docs/``), so that the page reads right where it lies;
at build time the link is pointed at the published copy. A figure that does not exist is
a broken link, which ``mkdocs build --strict`` fails on.
"""

from __future__ import annotations

import posixpath
import re
from pathlib import Path

from mkdocs.structure.files import File

LINK = re.compile(r"\]\(([^)\s]*results/figures/[^)\s]+)\)")


def _figures(config) -> Path:
    return Path(config["config_file_path"]).parent / "results" / "figures"


def on_files(files, config):
    folder = _figures(config)
    for png in sorted(folder.glob("*.png")):
        files.append(File(f"figures/{png.name}", src_dir=str(folder.parent), dest_dir=config["site_dir"],
                          use_directory_urls=config["use_directory_urls"]))
    return files


def on_page_markdown(markdown, page, config, files):
    folder = _figures(config).resolve()
    page_dir = Path(page.file.abs_src_path).parent

    def published(match):
        target = (page_dir / match.group(1)).resolve()
        if target.parent != folder:
            return match.group(0)
        here = posixpath.dirname(page.file.src_uri)
        return "](" + posixpath.relpath(f"figures/{target.name}", here or ".") + ")"

    return LINK.sub(published, markdown)
