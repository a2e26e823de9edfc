"""Job kinds. Each kind is a module exposing ``Params`` (pydantic), ``check_inputs(kinds)`` and
``run(ctx) -> JobOutput``; the module is imported lazily so the API starts without loading engines."""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from types import ModuleType
from typing import Any


@dataclass(frozen=True)
class JobKind:
    name: str
    title: str
    module_name: str
    # Only a team admin may start it, and only admins see it listed: the self-test can hold a
    # worker for up to 600 s while doing no analysis, so any coach could otherwise fill the queue.
    admin_only: bool = False

    def module(self) -> ModuleType:
        return importlib.import_module(self.module_name)

    def validate_params(self, params: dict[str, Any]) -> dict[str, Any]:
        """Fill defaults and check types and ranges; raises pydantic.ValidationError."""
        return self.module().Params.model_validate(params).model_dump(mode="json")

    def check_inputs(self, trial_kinds: list[str]) -> None:
        """Raise ValueError (coach's words) when the chosen recordings cannot feed this kind."""
        self.module().check_inputs(trial_kinds)

    def defaults(self) -> dict[str, Any]:
        """The value of every parameter that has one (required ones, e.g. a baseline's signal, are absent)."""
        from pydantic_core import to_jsonable_python

        fields = self.module().Params.model_fields
        return {
            name: to_jsonable_python(f.get_default(call_default_factory=True))
            for name, f in fields.items()
            if not f.is_required()
        }

    def params_schema(self) -> dict[str, Any]:
        return self.module().Params.model_json_schema()


KINDS: dict[str, JobKind] = {
    k.name: k
    for k in (
        JobKind("selftest", "Self-test of the job queue", "xcski.jobs.selftest", admin_only=True),
        JobKind("simulation", "Skate-skier simulation (leg propulsion forces)", "xcski.jobs.simulation"),
        JobKind("baseline_build", "Build a technique baseline", "xcski.jobs.baseline"),
        JobKind("dtw_compare", "Compare trials with a baseline (DTW)", "xcski.jobs.compare"),
        JobKind("pole_analysis", "Pole angles, pole plant and lift", "xcski.jobs.poles"),
    )
}


def available_kinds() -> dict[str, JobKind]:
    """Kinds whose module is importable in this build."""
    out = {}
    for name, kind in KINDS.items():
        try:
            kind.module()
        except ModuleNotFoundError as exc:
            if exc.name == kind.module_name:
                continue
            raise
        out[name] = kind
    return out


def get_kind(name: str) -> JobKind | None:
    return available_kinds().get(name)
