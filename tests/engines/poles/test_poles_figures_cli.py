"""Pole figures (built from stored result arrays) and the `xcski poles` command on files from our writers."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import plotly.graph_objects as go
import pytest
from xcski import io as readers
from xcski.cli import main
from xcski.engines.poles import analyze
from xcski.engines.poles.synthetic import pole_session
from xcski.figures.poles import (
    METHOD_LABELS,
    acceleration_figure,
    cycle_detail_figure,
    roll_pitch_figure,
    timing_error_histogram,
)


@pytest.fixture(scope="module")
def small():
    return pole_session(n_cycles=12, rate=500.0, seed=21)


@pytest.fixture(scope="module")
def arrays(small):
    s = small
    r = analyze(
        s.grip.acc,
        s.grip.gyro,
        s.grip.rate,
        pole_length=s.pole_length,
        button_time=s.button_time,
        button_state=s.button_state,
        force=s.force,
    )
    return r.to_arrays()


def _axis_titles(fig: go.Figure) -> list[str]:
    lay = fig.to_dict()["layout"]
    return [v["title"]["text"] for k, v in lay.items() if k.startswith(("xaxis", "yaxis")) and "title" in v]


def test_figures_have_titled_axes_with_units(arrays, tmp_path: Path) -> None:
    # the API draws stored results: go through an npz round trip like the job artifact
    np.savez(tmp_path / "r.npz", **arrays)
    with np.load(tmp_path / "r.npz") as stored:
        loaded = {k: stored[k] for k in stored.files}
    for fig in (
        roll_pitch_figure(loaded),
        acceleration_figure(loaded),
        cycle_detail_figure(loaded, 2),
        timing_error_histogram(loaded),
    ):
        assert isinstance(fig, go.Figure)
        titles = _axis_titles(fig)
        assert titles and all("(" in t and ")" in t for t in titles), titles
        json.dumps(fig.to_plotly_json(), default=lambda o: o.tolist())
    hist = timing_error_histogram(loaded)
    names = {tr.name for tr in hist.data}
    assert len(names) == 3  # pendulum, fasel, myklebust (no tip IMU → no velocity ratio)
    # bars of 2 ms on multiples of 2 ms: each event in the bin around its bar, every event counted
    for tr in hist.data:
        assert tr.type == "bar" and tr.width == 2.0
        x, y = np.asarray(tr.x), np.asarray(tr.y)
        event = "plant" if tr.yaxis == "y" else "lift"
        key = next(
            f"validation_{m}_{event}_diff_ms" for m, label in METHOD_LABELS.items() if label == tr.name
        )
        d = loaded[key][np.isfinite(loaded[key])]
        assert y.sum() == d.size
        assert np.allclose((x - 1.0) % 2.0, 0.0)  # left edges on the 2 ms grid
        for lo, count in zip(x - 1.0, y, strict=True):
            assert count == np.count_nonzero((d >= lo) & (d < lo + 2.0))
    rp = roll_pitch_figure(loaded)
    pitch = next(tr for tr in rp.data if tr.name == "pitch")
    np.testing.assert_allclose(np.asarray(pitch.y), np.degrees(loaded["pitch"]))


def test_figure_errors(arrays) -> None:
    with pytest.raises(ValueError, match="cycle 99"):
        cycle_detail_figure(arrays, 99)
    with pytest.raises(ValueError, match="lack"):
        roll_pitch_figure({"time": arrays["time"]})


def test_cli_writes_json_and_cycle_csv(small, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    s = small
    readers.write_imu_csv(tmp_path / "grip.csv", s.grip.time, s.grip.acc, s.grip.gyro)
    readers.write_imu_csv(tmp_path / "tip.csv", s.tip.time, s.tip.acc, s.tip.gyro)
    readers.write_button_log(tmp_path / "button.csv", s.button_time, s.button_state)
    out, cyc = tmp_path / "out.json", tmp_path / "cycles.csv"
    code = main(
        [
            "poles",
            str(tmp_path / "grip.csv"),
            "--tip",
            str(tmp_path / "tip.csv"),
            "--button",
            str(tmp_path / "button.csv"),
            "--pole-length",
            str(s.pole_length),
            "--tip-offset",
            str(s.tip.offset[2]),
            "--json",
            str(out),
            "--cycles-csv",
            str(cyc),
        ]
    )
    assert code == 0
    d = json.loads(out.read_text())
    assert d["sync"]["tip"]["residual_rms_ms"] <= 1.0
    assert len(d["cycle_rows"]) == 11
    plant = next(r for r in d["validation"] if r["method"] == "pendulum" and r["event"] == "plant")
    assert plant["detection_rate"] == 1.0 and abs(plant["bias_ms"]) <= 3.0
    rows = list(csv.DictReader(cyc.open()))
    assert len(rows) == 11 and "pitch_plant_deg" in rows[0]
    np.testing.assert_allclose([float(r["plant_time_s"]) for r in rows], s.plant_times[:-1], atol=0.003)
    assert "11 cycles" in capsys.readouterr().out


def test_cli_reports_bad_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "grip.csv"
    bad.write_text("not,an,imu\n1,2\n")
    assert main(["poles", str(bad), "--json", str(tmp_path / "o.json")]) == 2
    assert "grip.csv" in capsys.readouterr().err


def test_the_page_says_which_method_produced_the_numbers(small) -> None:
    """Issue 23: the chart and table titles name the orientation method (and, for the thesis method,
    whether its 10-Hz gyro prefilter ran) and the contact method of the cycle table."""
    from xcski.jobs.kinds import poles as pole_job

    s = small
    kw = dict(pole_length=s.pole_length, methods=("pendulum",))
    for gains, words in (({}, "thesis"), ({"prefilter": False}, "prefilter off")):
        r = analyze(
            s.grip.acc, s.grip.gyro, s.grip.rate, orientation_method="mcginnis", **kw, orientation_gains=gains
        )
        summary = r.summary()
        summary["cycle_rows"] = r.cycle_rows()
        title = pole_job.figures(summary, r.to_arrays())["roll_pitch"][0]
        assert "thesis method" in title and words in title and "events: pendulum" in title
        assert "thesis method" in pole_job.tables(summary, r.to_arrays())["cycles"][0]
    default = analyze(s.grip.acc, s.grip.gyro, s.grip.rate, **kw).summary()
    assert "pole method" in pole_job.method_label(default)
    params = pole_job.Params.model_validate({"pole_length": 1.45, "mcginnis_prefilter": False})
    assert params.mcginnis_prefilter is False
