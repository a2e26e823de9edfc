"""The list of job kinds: name, title, module (a ``xcski.jobs.kinds.JobKind``), who may start it.

A kind's module is imported the first time it is needed, so the API starts without loading engines."""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Any, cast

from xcski.jobs import kinds


@dataclass(frozen=True)
class JobKind:
    name: str
    title: str
    module_name: str
    # Only a team admin may start it, and only admins see it listed: the self-test can hold a
    # worker for up to 600 s while doing no analysis, so any coach could otherwise fill the queue.
    admin_only: bool = False

    def module(self) -> kinds.JobKind:
        # A module is a JobKind by what it defines (tests/jobs/test_kinds.py checks every one).
        return cast(kinds.JobKind, importlib.import_module(self.module_name))

    def validate_params(self, params: dict[str, Any]) -> dict[str, Any]:
        """Fill defaults and check types and ranges; raises pydantic.ValidationError."""
        return self.module().Params.model_validate(params).model_dump(mode="json")

    def check_inputs(self, trial_kinds: list[str], params: dict[str, Any] | None = None) -> None:
        """Raise ValueError (coach's words) when the chosen recordings (with these validated
        parameters) cannot feed this kind."""
        self.module().check_inputs(trial_kinds, params)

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
        """The parameters' JSON schema with the launch form's words merged in (the kind's ``FORM``):
        ``title`` in coach words, ``x-unit``, ``description`` = one line of help, ``x-advanced`` for the
        folded ones, ``x-choices`` (value → words); the original description moves to ``x-detail``."""
        module = self.module()
        schema = module.Params.model_json_schema()
        form: dict[str, kinds.FieldWords] = getattr(module, "FORM", {})
        props = schema.get("properties", {})
        for name, words in form.items():
            prop = props.get(name)
            if prop is None:
                continue
            if prop.get("description"):
                prop["x-detail"] = prop["description"]
            prop["title"] = words.label
            if words.help:
                prop["description"] = words.help
            if words.unit:
                prop["x-unit"] = words.unit
            if words.advanced:
                prop["x-advanced"] = True
            if words.choices:
                prop["x-choices"] = dict(words.choices)
        return schema


KINDS: dict[str, JobKind] = {
    k.name: k
    for k in (
        JobKind("selftest", "Self-test of the job queue", "xcski.jobs.kinds.selftest", admin_only=True),
        JobKind("simulation", "Stroke forces (simulation)", "xcski.jobs.kinds.simulation"),
        JobKind("baseline_build", "Build baseline", "xcski.jobs.kinds.baseline"),
        JobKind("dtw_compare", "Baseline comparison (DTW)", "xcski.jobs.kinds.compare"),
        JobKind("pole_analysis", "Pole angles", "xcski.jobs.kinds.poles"),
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
