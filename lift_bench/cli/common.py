"""What every command shares: the Typer app, the error wrapper (one line, exit code 2 for
bad input) and the results root."""

from __future__ import annotations

import functools
import time
import traceback
from pathlib import Path
from typing import List, Optional

import typer

from .. import staging
from ..errors import ModelRunError, UserError

app = typer.Typer(
    help=(
        "Benchmark mesoscopic traffic models (SUMO MESO, SUMO meso-LTM, our LIFT) against SUMO's "
        "microscopic simulation and kinematic-wave theory, on the same vehicle departures."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help text is plain: "[default: ...]" is shown, not taken for markup
)

RESULTS = Path("results")


class Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C: every ``finally`` and clean-up runs."""


def on_sigterm(signum, frame):
    raise Terminated()


def comma_list(value: Optional[str]) -> Optional[List[str]]:
    if value is None:
        return None
    items = [v.strip() for v in value.split(",") if v.strip()]
    if not items:
        raise UserError("expected a comma-separated list, got an empty one")
    return items


def user_errors(func):
    """One line on stderr for every way a command can end badly: a UserError, or a file
    that cannot be read or written, exit 2; a model crash exit 1; Ctrl-C or SIGTERM exit
    130 or 143; any other exception (a bug) exit 1, its traceback in a log file it names."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        try:
            return func(*args, **kwargs)
        except typer.Exit:  # a command's own exit code
            raise
        except UserError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(2) from None
        except ModelRunError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(1) from None
        except KeyboardInterrupt as exc:
            terminated = isinstance(exc, Terminated)
            typer.echo(f"{'terminated' if terminated else 'interrupted'}: stopped, nothing of it kept", err=True)
            raise typer.Exit(143 if terminated else 130) from None
        except OSError as exc:
            if exc.filename is None:
                _internal_error(exc)
            typer.echo(f"error: {exc.filename}: {exc.strerror}", err=True)
            raise typer.Exit(2) from None
        except Exception as exc:  # noqa: BLE001 - a bug: one line, the traceback kept
            _internal_error(exc)

    return wrapper


def _internal_error(exc: Exception):
    """A bug: one line, and its traceback kept in the user's cache folder (never the
    results, never the system's temporary folder)."""
    folder = staging.cache_folder() / "errors"
    log = folder / f"error-{time.strftime('%Y%m%d-%H%M%S')}-{id(exc):x}.log"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        log.write_text(traceback.format_exc())
        where = f" (traceback in {log})"
    except OSError:
        where = ""
    typer.echo(f"error: internal error: {type(exc).__name__}: {exc}{where}", err=True)
    raise typer.Exit(1) from None


