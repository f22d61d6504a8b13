"""The command line's own help: every option says its default, and names its value."""

from __future__ import annotations

import re

import pytest

from lift_bench import __version__, cli

COMMANDS = sorted(cli.command().commands)


def _options(text: str) -> list[str]:
    """The help's option entries, each on one line."""
    block = text.split("Options:", 1)[1]
    return [" ".join(entry.split()) for entry in re.split(r"\n  (?=-)", "\n" + block) if entry.strip()]


@pytest.mark.parametrize("command", COMMANDS)
def test_every_option_shows_its_default_and_a_readable_value_name(command, capsys):
    assert cli.main([command, "--help"]) == 0
    text = capsys.readouterr().out
    options = [o for o in _options(text) if not o.startswith("--help")]
    assert options, text
    for option in options:
        assert "[default:" in option, f"{command}: {option}"
        words = option.split()
        if words[1] != "/" and words[1].isupper():  # an option with a value (not a flag pair)
            assert re.fullmatch(r"[A-Z_]+", words[1]), f"{command}: {option}"
    assert "<str>" not in text and "<float>" not in text and "<int>" not in text and "<path>" not in text


def test_the_commands_are_those_the_readme_lists():
    assert set(COMMANDS) == {"build", "run", "bench", "sweep", "compare", "fd", "timespace", "ncurves", "report",
                             "export", "calibrate", "clean"}


def test_version(capsys):
    assert cli.main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"liftbench {__version__}"


def test_an_option_names_what_it_takes_in_each_command(capsys):
    """calibrate's --out is the preset file it writes; run's is the results folder."""
    shown = {}
    for command in ("calibrate", "run"):
        assert cli.main([command, "--help"]) == 0
        option = next(o for o in _options(capsys.readouterr().out) if o.startswith("--out "))
        shown[command] = option.split()[1]
    assert shown == {"calibrate": "FILE", "run": "DIR"}
