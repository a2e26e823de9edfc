"""DTW figures (titled axes with units, data as given) and the `xcski dtw` command."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import dtw as dtwpy
import numpy as np
import pytest
from xcski.engines.dtw import dtw
from xcski.engines.technique import build_baseline, compare_to_baseline, evolution, group_mean_sd
from xcski.figures.dtw import (
    aligned_sequences_figure,
    baseline_envelope_figure,
    evolution_figure,
    feature_means_figure,
    local_deviation_figure,
    raw_sequences_figure,
)
from xcski.figures.style import OKABE_ITO


def cycles() -> list[np.ndarray]:
    return [np.sin(np.linspace(0, 2 * np.pi, n, endpoint=False)) * 30 + 30 for n in (90, 100, 110)]


def test_sequence_figures_show_the_data_and_units() -> None:
    a, b = cycles()[0], cycles()[2]
    raw = raw_sequences_figure(a, b, 100.0, 120.0, unit="deg")
    assert raw.layout.xaxis.title.text == "time (s)" and "deg" in raw.layout.yaxis.title.text
    np.testing.assert_allclose(raw.data[1].x, np.arange(b.size) / 120.0)
    r = dtw(a, b)
    al = aligned_sequences_figure(a, b, r.path)
    np.testing.assert_array_equal(al.data[0].y, a[r.path[:, 0]])
    np.testing.assert_array_equal(al.data[1].y, b[r.path[:, 1]])
    with pytest.raises(ValueError, match="k×2"):
        aligned_sequences_figure(a, b, np.zeros(3))


def test_baseline_figures() -> None:
    cs = cycles()
    b = build_baseline(cs, fs=100.0, signal="right knee flexion", unit="deg")
    c = compare_to_baseline([cs[0] + 2.0, cs[1]], b)
    env = baseline_envelope_figure(b, c, cycle=0)
    assert env.layout.xaxis.title.text == "cycle (%)"
    assert env.layout.yaxis.title.text == "right knee flexion (deg)"
    np.testing.assert_allclose(env.data[1].y, b.template)
    np.testing.assert_allclose(env.data[2].y, c.aligned[0])
    assert list(env.layout.colorway) == list(OKABE_ITO)
    with pytest.raises(ValueError, match="cycle 5"):
        baseline_envelope_figure(b, c, cycle=5)
    dev = local_deviation_figure(c, b)
    np.testing.assert_allclose(dev.data[-1].y, c.local_deviation.mean(axis=0))
    feats = feature_means_figure(group_mean_sd({"left": [55.0, 57.0], "right": [60.0, 62.0, 61.0]}))
    assert list(feats.data[0].y) == [56.0, 61.0]
    ev = evolution([("2026-01-01", c), ("2026-02-01", compare_to_baseline(cs[2], b))])
    fig = evolution_figure(ev, ["distance"])
    assert list(fig.data[0].x) == ["2026-01-01", "2026-02-01"]
    assert fig.layout.yaxis.title.text == "DTW distance to baseline"
    with pytest.raises(ValueError, match="unknown series"):
        evolution_figure(ev, ["speed"])


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "xcski.cli", "dtw", *args], capture_output=True, text=True,
                          timeout=120)


def test_cli_writes_distance_and_path(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    a, b = np.cumsum(rng.normal(size=60)), np.cumsum(rng.normal(size=75))
    rows = "".join(f"{k / 100},{float(v)!r}\n" for k, v in enumerate(a))
    (tmp_path / "a.csv").write_text("time,knee\n" + rows)
    (tmp_path / "b.csv").write_text("knee\n" + "".join(f"{float(v)!r}\n" for v in b))
    out = tmp_path / "out.json"
    p = run_cli(str(tmp_path / "a.csv"), str(tmp_path / "b.csv"), "--column", "knee", "--window", "20",
                "--json", str(out))
    assert p.returncode == 0, p.stderr
    res = json.loads(out.read_text())
    ref = dtwpy.dtw(a, b, dist_method="cityblock", step_pattern=dtwpy.symmetric1, window_type="sakoechiba",
                    window_args={"window_size": 20})
    assert res["distance"] == pytest.approx(ref.distance, rel=1e-12)
    assert res["path"] == np.column_stack((ref.index1, ref.index2)).tolist()


def test_cli_reports_bad_files(tmp_path: Path) -> None:
    (tmp_path / "a.csv").write_text("time,knee\n0,1\n0.01,x\n")
    (tmp_path / "b.csv").write_text("1\n2\n")
    p = run_cli(str(tmp_path / "a.csv"), str(tmp_path / "b.csv"), "--column", "knee", "--json", "-")
    assert p.returncode == 2 and "line 3" in p.stderr
    (tmp_path / "a.csv").write_text("time,knee\n0,1\n0.01,2\n")
    p = run_cli(str(tmp_path / "a.csv"), str(tmp_path / "b.csv"), "--json", "-")
    assert p.returncode == 2 and "choose with --column" in p.stderr
