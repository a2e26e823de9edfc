"""Job kinds: one module per kind, each one a ``JobKind``.

The machinery (queue, dispatcher, runner, executors) lives one level up and knows a kind only
through this contract; the registry (``xcski.jobs.registry``) lists the kinds and imports a module
the first time it is needed, so the API starts without loading the engines.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np
from pydantic import BaseModel

from xcski.jobs.context import JobContext, JobOutput, TrialInput

# name → (title, builder of a plotly figure)
FigureSpecs = dict[str, tuple[str, Callable[[], Any]]]
# name → (title, column headers with units, rows)
TableSpecs = dict[str, tuple[str, list[str], list[list[Any]]]]
# (job row, its input recordings, changed values, stored arrays) → (plotly figure, summary)
WhatIf = Callable[
    [Any, list[TrialInput], dict[str, float], dict[str, np.ndarray]], tuple[Any, dict[str, Any]]
]


class FieldWords(NamedTuple):
    """A parameter as the launch form shows it: coach words, unit, one line of help, folded or not, and
    words for the choices of a select (value → words). A kind's ``FORM`` maps parameter names to these;
    the parameter's own description stays in the API schema for the scientist (``x-detail``)."""

    label: str
    unit: str = ""
    help: str = ""
    advanced: bool = False
    choices: Mapping[str, str] | None = None


@runtime_checkable
class JobKind(Protocol):
    """What every job kind module provides.

    - ``Params``: the parameters (pydantic), checked when the job is submitted (a 422 names the fault);
    - ``check_inputs``: which recordings it accepts (raises ValueError in the coach's words);
    - ``run``: the work, in a worker process, from a ``JobContext``;
    - ``figures`` / ``tables``: what its result page shows, built from the stored summary and arrays;
    - ``what_if``: a quick re-run with changed values, or None when the kind has none.
    """

    Params: type[BaseModel]
    what_if: WhatIf | None

    def check_inputs(self, trial_kinds: list[str], params: Mapping[str, Any] | None = None) -> None: ...

    def run(self, ctx: JobContext) -> JobOutput: ...

    def figures(self, summary: dict[str, Any], arrays: dict[str, np.ndarray]) -> FigureSpecs: ...

    def tables(self, summary: dict[str, Any], arrays: dict[str, np.ndarray]) -> TableSpecs: ...
