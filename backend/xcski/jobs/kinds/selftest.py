"""Built-in `selftest` job: exercises the queue end to end before (and besides) the engines.

It integrates a harmonic oscillator with the velocity-Verlet scheme, whose energy error is bounded by
O((ω·dt)²), so the result can be checked against the closed-form solution x(t) = cos(ωt).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import numpy as np
from pydantic import BaseModel, Field

from xcski.jobs.context import JobContext, JobError, JobOutput


class Params(BaseModel):
    steps: int = Field(10, ge=1, le=10_000, description="number of progress steps")
    seconds: float = Field(0.0, ge=0.0, le=600.0, description="wall time to spread over the steps (s)")
    fail: bool = Field(False, description="fail on purpose after the first step (tests the error path)")


def run(ctx: JobContext) -> JobOutput:
    params = Params.model_validate(ctx.params)
    omega, dt_step = 2.0 * np.pi, 1e-3
    n_per_step = 200
    x, v = 1.0, 0.0
    xs = np.empty(params.steps * n_per_step)
    pause = params.seconds / params.steps
    for step in range(params.steps):
        for k in range(n_per_step):
            a = -(omega**2) * x
            x += v * dt_step + 0.5 * a * dt_step**2
            v += 0.5 * (a - omega**2 * x) * dt_step
            xs[step * n_per_step + k] = x
        if params.fail and step == 0:
            raise JobError("the self-test was asked to fail (fail=true)", "Params.fail set")
        if pause:
            time.sleep(pause)
        ctx.progress((step + 1) / params.steps, f"step {step + 1} of {params.steps}")
    t = dt_step * np.arange(1, xs.size + 1)
    exact = np.cos(omega * t)
    energy = 0.5 * v**2 + 0.5 * omega**2 * x**2
    return JobOutput(
        summary={
            "steps": params.steps,
            "max_error": float(np.max(np.abs(xs - exact))),
            "relative_energy_error": float(abs(energy / (0.5 * omega**2) - 1.0)),
        },
        arrays={"t": t, "x": xs, "x_exact": exact},
    )


def check_inputs(trial_kinds: list[str], params: Mapping[str, Any] | None = None) -> None:
    """The self-test takes no recordings; any are ignored."""


def figures(summary: dict, arrays: dict[str, np.ndarray]) -> dict[str, tuple[str, object]]:
    from xcski.figures.selftest import oscillator_figure

    return {
        "oscillator": (
            "Oscillator vs closed form",
            lambda: oscillator_figure(arrays["t"], arrays["x"], arrays["x_exact"]),
        )
    }


def tables(summary: dict, arrays: dict[str, np.ndarray]) -> dict[str, tuple[str, list[str], list[list]]]:
    step = max(1, arrays["t"].size // 50)
    rows = [
        [float(t), float(x), float(e)]
        for t, x, e in zip(arrays["t"][::step], arrays["x"][::step], arrays["x_exact"][::step], strict=True)
    ]
    return {"samples": ("Sampled positions", ["time_s", "x_m", "x_exact_m"], rows)}


what_if = None  # no quick re-run for this kind (JobKind.what_if)
