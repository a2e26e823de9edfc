"""api.balance: the shared connection counts and each web process's share."""

from __future__ import annotations

import pytest
from xcski.api.balance import ConnectionSlots
from xcski.shared_counters import reset_counters


def test_a_process_over_its_share_sheds_the_difference(tmp_path) -> None:
    path = tmp_path / "web-connections-8000"
    reset_counters(path, 3)
    a, b, c = (ConnectionSlots(path, k, 3) for k in range(3))
    assert a.excess(16) == 16 - 6  # alone so far: the share is ceil(16 / 3)
    assert b.excess(4) == 0
    assert c.excess(1) == 0
    assert a.counts() == [16, 4, 1]
    assert a.excess(16) == 16 - 7  # ceil(21 / 3)
    assert b.excess(7) == 0  # [16, 7, 1]: share 8
    assert a.excess(8) == 8 - 6  # [8, 7, 1]: share ceil(16 / 3)
    assert ConnectionSlots(path, 2, 3).excess(9) == 9 - 8  # a restarted process overwrites its slot
    assert a.counts() == [8, 7, 9]
    assert c.excess(6) == 0
    assert a.excess(7) == 0  # [7, 7, 6] is as even as 20 connections get; no churn


def test_slots_refuse_a_wrong_index_or_a_short_file(tmp_path) -> None:
    path = tmp_path / "slots"
    reset_counters(path, 2)
    with pytest.raises(ValueError, match="index 2"):
        ConnectionSlots(path, 2, 2)
    with pytest.raises(ValueError, match="fewer than 3"):
        ConnectionSlots(path, 0, 3)
