"""Every job kind is a JobKind: the result pages and the API rely on the contract, not on probing."""

from __future__ import annotations

import pytest
from xcski.jobs.kinds import JobKind
from xcski.jobs.registry import KINDS


@pytest.mark.parametrize("name", sorted(KINDS))
def test_every_kind_module_keeps_the_contract(name: str) -> None:
    module = KINDS[name].module()
    assert isinstance(module, JobKind)
    for member in ("check_inputs", "run", "figures", "tables"):
        assert callable(getattr(module, member))
    assert module.what_if is None or callable(module.what_if)
    assert KINDS[name].title and KINDS[name].title[0].isupper()


def test_only_the_simulation_has_a_what_if() -> None:
    assert [n for n, k in KINDS.items() if k.module().what_if is not None] == ["simulation"]
