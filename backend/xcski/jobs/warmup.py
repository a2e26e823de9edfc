"""Warm a fresh pool worker before its first job: the coach who clicks Run should not wait for it.

A spawned worker starts cold. Measured on this 2-core machine under load, the first 30-stroke
simulation after a server start waited ~5 s for the worker to start, ~4 s for the job kinds' imports
(scipy, numba, the engines) and ~2 s for numba to load its cached kernels — more than the
simulation itself. The pool's initializer starts :func:`warm_up` in a thread of every worker it
starts, once, so the work is done while the coach is still uploading; a job that arrives meanwhile
is not held back (it shares the imports already made). benchmarks/click_to_answer.py measures it.
"""

from __future__ import annotations

import logging
import time

log = logging.getLogger(__name__)


def warm_up() -> float:
    """Import every job kind and run a one-stroke reference simulation and its steady state (which
    loads the simulation's compiled kernels); returns the seconds it took. Never raises: a worker
    that could not warm up still runs jobs, only its first one is slower."""
    started = time.perf_counter()
    try:
        from xcski.engines import simulation as sim
        from xcski.jobs.registry import available_kinds

        for kind in available_kinds().values():
            kind.module()
        # a simulation job ends with the steady state (its own compiled kernels)
        sim.steady_state(sim.simulate(model=1, preset="thesis", strokes=1))
    except Exception:  # noqa: BLE001 - warming is an optimisation, never a reason for a broken pool
        log.exception("warming the job worker failed; its first job loads what it needs itself")
    return time.perf_counter() - started
