"""The comparison result in the coach's words: verdicts with p and effect size, the headline sentence,
and the amplitude / timing charts showing the numbers they are given (degrees at the edge)."""

from __future__ import annotations

import re

import numpy as np
from xcski.engines.technique import build_baseline, compare_to_baseline
from xcski.figures.dtw import amplitude_deviation_figure, timing_shift_figure
from xcski.jobs.kinds.compare import headline
from xcski.jobs.signals import display_comparison


def knee(n: int, swing: float = 0.0, rng: np.random.Generator | None = None) -> np.ndarray:
    u = np.arange(n) / n
    noise = 0.005 * rng.standard_normal(n) if rng is not None else 0.0
    deg = 5 + 15 * np.exp(-((u - 0.15) / 0.07) ** 2) + (60 + swing) * np.exp(-((u - 0.7) / 0.08) ** 2)
    return np.deg2rad(deg) + noise


def test_headline_and_charts_say_what_changed_and_where() -> None:
    rng = np.random.default_rng(1)
    members = [knee(int(n), rng=rng) for n in rng.integers(95, 105, 12)]
    b = build_baseline(members, 100.0, unit="rad", max_iter=5)
    same = compare_to_baseline([knee(int(n), rng=rng) for n in rng.integers(95, 105, 8)], b)
    more = compare_to_baseline([knee(int(n), swing=8.0, rng=rng) for n in rng.integers(95, 105, 8)], b)
    assert more.tests["peak"]["changed"] and more.tests["peak"]["verdict"].startswith("changed (p")
    words = headline(more, "rad")
    assert "peak value changed (p" in words and "effect +" in words
    found = re.search(r"largest amplitude change \+([\d.]+) deg at (\d+) % of the cycle", words)
    assert found and abs(float(found[1]) - 8.0) < 1.0 and abs(int(found[2]) - 70) <= 5
    assert not same.tests["peak"]["changed"]
    shown = display_comparison(more, "rad")
    at = shown.amplitude_timing
    # Degrees at the edge: the 8° larger swing peak shows as about +8 deg.
    assert abs(at["peak_amplitude"] - 8.0) < 1.0
    fig = amplitude_deviation_figure(at, unit="deg", signal="right knee")
    np.testing.assert_allclose(fig.data[-1].y, at["amplitude_mean"])
    np.testing.assert_allclose(fig.data[-1].x, 100 * np.asarray(at["phase"]))
    assert "°" in fig.layout.yaxis.title.text and f"{100 * at['peak_phase']:.0f} %" in fig.layout.title.text
    tf = timing_shift_figure(at)
    np.testing.assert_allclose(tf.data[-1].y, 100 * np.asarray(at["timing_mean"]))
    assert "% of cycle" in tf.layout.yaxis.title.text
