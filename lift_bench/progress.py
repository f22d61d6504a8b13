"""Progress on the terminal (rich): one bar per model of a run, one bar for a sweep's runs.
Both show nothing when disabled (--no-progress)."""

from __future__ import annotations


class _Display:
    """A rich ``Progress`` (``self.progress``) as a context manager."""

    progress = None

    def __enter__(self):
        self.progress.__enter__()
        return self

    def __exit__(self, *exc):
        return self.progress.__exit__(*exc)

    def stop(self) -> None:
        self.progress.stop()


class RunDisplay(_Display):
    """One bar per model (rich), fed from the workers' (model, simulated time) messages."""

    def __init__(self, models, horizon, enabled):
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        self.progress = Progress(
            TextColumn("{task.description:>9}"), BarColumn(), TextColumn("{task.completed:>6.0f}/{task.total:.0f} s"),
            TimeElapsedColumn(), disable=not enabled, transient=False,
        )
        self.tasks = {m: self.progress.add_task(m, total=horizon) for m in models}

    def update(self, model: str, t: float) -> None:
        self.progress.update(self.tasks[model], completed=t)


class SweepDisplay(_Display):
    """One bar: model runs done of all, with running and failed counts and the time left."""

    def __init__(self, enabled: bool):
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

        self.progress = Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed:.0f}/"
                                 "{task.total:.0f} runs"), TimeElapsedColumn(), TextColumn("left"),
                                 TimeRemainingColumn(), disable=not enabled)
        self.task = None

    def update(self, done: int, running: int, failed: int, total: int) -> None:
        if self.task is None:
            self.task = self.progress.add_task("", total=total)
        self.progress.update(self.task, completed=done, description=f"running {running} · failed {failed}")
