"""The ``liftbench`` command line: parse options, delegate, turn bad input into exit code 2.

One module per group of commands (``runs``, ``sweeps``, ``analysis``, ``calibration``), each
registering its commands on the one app of ``common``; this module puts them in order
and is the entry point."""

from __future__ import annotations

import signal
from typing import List, Optional

import typer

# each module registers its commands on the app; --help lists them in this order
from . import runs, sweeps  # noqa: F401, I001
from . import analysis, calibration  # noqa: F401, I001
from .common import app, on_sigterm

__all__ = ["app", "command", "main"]


def _show_version(value: bool) -> None:
    if value:
        from .. import __version__

        typer.echo(f"liftbench {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: bool = typer.Option(False, "--version", callback=_show_version, is_eager=True,
                                 help="Show the version and exit."),
) -> None:
    signal.signal(signal.SIGTERM, on_sigterm)


# what an option's value is, for the help: "--horizon SECONDS", not "--horizon <float>"
METAVARS = {
    "horizon": "SECONDS", "agg": "SECONDS", "fd_agg": "SECONDS", "seed": "N", "seeds": "SEEDS",
    "repeat": "N", "vehicles": "N", "workers": "N", "top": "N", "cycles": "N", "models": "MODELS",
    "params": "PRESET", "out": "DIR", "figures": "DIR", "resume": "SWEEP_DIR", "threshold": "VEH_PER_KM",
    "sizes": "SIDES", "scheduler": "ADDRESS", "sigma": "X", "edges": "EDGES", "ref": "MODEL",
    "scenario": "SCENARIO", "target": "TARGET", "route": "EDGES", "uxsim_core": "CORE", "gap_seconds": "SECONDS",
}
# where one command's option of that name is something else: calibrate's --out is the preset file
COMMAND_METAVARS = {("calibrate", "out"): "FILE"}


def command():
    """The click command of the app, with the metavars above (typer would show the
    Python type)."""
    group = typer.main.get_command(app)
    for name, sub in group.commands.items():
        for param in sub.params:
            metavar = COMMAND_METAVARS.get((name, param.name)) or METAVARS.get(param.name, param.name.upper())
            if param.param_type_name == "argument":
                param.metavar = metavar
                param.display_type_rich = lambda ctx: None  # the name says it: no "<str>" after it
            elif not param.is_flag:
                param.metavar = metavar
    return group


def main(argv: Optional[List[str]] = None) -> int:
    """The ``liftbench`` entry point (``argv`` None: the process's arguments): the app, with
    usage errors (a missing argument, an option that is not a number) in one line and exit
    code 2; returns the exit code."""
    try:
        code = command().main(args=argv, prog_name="liftbench", standalone_mode=False)
    except typer.Abort:
        typer.echo("interrupted: stopped, nothing of it kept", err=True)
        return 130
    except typer.TyperException as exc:  # typer's click: UsageError, BadParameter, ...
        if not exc.format_message():  # no arguments at all: the help, already printed
            return 0
        ctx = getattr(exc, "ctx", None)
        hint = f" (see: {ctx.command_path} --help)" if ctx is not None else ""
        typer.echo(f"error: {exc.format_message()}{hint}", err=True)
        return getattr(exc, "exit_code", 2)
    return code if isinstance(code, int) else 0
