"""The session report's plotly.js bundle: the basic one (scatter, bar, pie) when its charts need no
more, the full one otherwise; the vendored basic bundle is the plotly.js version the Python package
ships (figures/vendor/SOURCE.md)."""

from __future__ import annotations

import re

import numpy as np
import plotly.offline
from xcski.figures.report import PLOTLY_BASIC_JS, ReportSection, bundle_for, render_session_report
from xcski.figures.sweep import sweep_figure


def test_the_vendored_basic_bundle_is_the_python_packages_plotly_js_version() -> None:
    head = PLOTLY_BASIC_JS.read_text(encoding="utf-8")[:300]
    version = re.search(r"plotly\.js \(basic - minified\) v(\S+)", head)
    assert version is not None, head
    assert version.group(1) == plotly.offline.get_plotlyjs_version()


def _report(figures: list[dict]) -> str:
    section = ReportSection(
        title="t", status="succeeded", figures=[(f"f{i}", f) for i, f in enumerate(figures)]
    )
    return render_session_report(
        team="T",
        athlete={"name": "A"},
        session={"date": "2026-01-01"},
        recordings=[],
        sections=[section],
        generated_at="now",
    ).html


def test_lines_and_bars_get_the_basic_bundle_and_a_heatmap_the_full_one() -> None:
    lines = {"data": [{"type": "scatter", "x": [0, 1], "y": [1, 2]}, {"x": [0], "y": [0]}], "layout": {}}
    bars = {"data": [{"type": "bar", "x": [0], "y": [3]}], "layout": {}}
    heat = {"data": [{"type": "heatmap", "z": [[1, 2], [3, 4]]}], "layout": {}}
    assert bundle_for([lines, bars]) == "basic"
    assert bundle_for([lines, heat]) == "full"
    assert bundle_for([]) == "basic"
    assert 'data-bundle="basic"' in _report([lines, bars])
    assert 'data-bundle="full"' in _report([lines, heat])


def test_the_sweep_heat_map_needs_the_full_bundle_and_its_line_chart_the_basic() -> None:
    grid = np.array([[a, b] for a in (1.0, 2.0) for b in (3.0, 4.0)])
    two = sweep_figure(["a", "b"], grid, np.array([5.0, 5.1, 5.2, 5.3]), 5.0).to_plotly_json()
    one = sweep_figure(["a"], grid[:, :1], np.array([5.0, 5.1, 5.2, 5.3]), 5.0).to_plotly_json()
    assert bundle_for([two]) == "full" and bundle_for([one]) == "basic"
