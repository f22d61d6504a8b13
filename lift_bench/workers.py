"""Worker processes for simulations: libsumo holds one simulation per process.

Workers are spawned (not forked) and used for one task each, so a simulation never shares
a process, its memory peak or its libsumo state with another.
"""

from __future__ import annotations

import multiprocessing as mp
import os

CONTEXT = mp.get_context("spawn")


def pool(tasks: int):
    """A pool of at most one worker per core (and per task), each used for one task."""
    return CONTEXT.Pool(max(1, min(tasks, os.cpu_count() or 1)), maxtasksperchild=1)


def in_fresh_process(func, *args):
    """``func(*args)`` in a new worker process; its result (or its exception) comes back."""
    with pool(1) as p:
        return p.apply(func, args)
