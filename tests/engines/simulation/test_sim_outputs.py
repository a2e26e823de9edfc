"""Result containers, figure builders and the `xcski simulate` command."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import plotly.graph_objects as go
import pytest
from xcski.cli import main
from xcski.engines.simulation import SimulationResult, joint_reactions
from xcski.figures import simulation as figs


def test_public_api_shapes(model2_30: SimulationResult) -> None:
    r = model2_30
    n = r.t.size
    assert r.q.shape == r.qd.shape == r.qdd.shape == (n, 18)
    assert r.lam.shape == (n, 17)
    assert r.masses.shape == (3,) and r.masses.sum() == pytest.approx(80.0 + 12.0 / 9.81)
    assert r.applied_forces.shape == (n, 3, 3)
    np.testing.assert_allclose(r.gravity, [0.0, 0.0, -9.81])
    assert r.ankle_force.shape == r.com.shape == (n, 3)
    assert r.com_speed.shape == r.constraint_violation.shape == (n,)
    assert np.all(np.diff(r.t) > 0)
    assert 3.0 < r.mean_speed < 6.0
    # the lower leg carries no external force (eq. 2.26: Q_R² = 0)
    assert np.all(r.applied_forces[:, 1] == 0.0)
    arrays = r.to_arrays()
    assert {"t", "q", "qd", "qdd", "lam", "ankle_force", "com", "com_speed", "constraint_violation"} <= set(
        arrays
    )
    summary = r.summary()
    text = json.dumps(summary, allow_nan=False)
    assert json.loads(text)["params"]["skating_angle_deg"] == 16.5
    assert len(summary["strokes"]) == 30
    assert summary["strokes"][0]["side"] == "left" and summary["strokes"][1]["side"] == "right"


def test_joint_reactions_split_of_minus_cq_t_lambda(model2_30: SimulationResult) -> None:
    r = model2_30
    ankle = joint_reactions(r, "ankle")
    # the ski pushes the lower leg with +λ and the lower leg pushes back on the ski (Newton's third law)
    np.testing.assert_allclose(ankle["force_1"], r.ankle_force, atol=1e-9)
    np.testing.assert_allclose(ankle["force_0"], -r.ankle_force, atol=1e-9)
    # the ankle lies off the lower leg's CoM, so its force has a moment about that CoM: ū × F
    arm = r.joint_points[:, 0] - r.q[:, 6:9]
    np.testing.assert_allclose(ankle["moment_1"], np.cross(arm, r.ankle_force), atol=1e-6)
    with pytest.raises(ValueError, match="unknown joint"):
        joint_reactions(r, "elbow")


def _titles(fig: go.Figure) -> tuple[str, str]:
    return fig.layout.xaxis.title.text, fig.layout.yaxis.title.text


def test_figures(model2_30: SimulationResult) -> None:
    r = model2_30
    for fig in (figs.com_path_xy(r), figs.com_path_xz(r), figs.speed(r), figs.force_components(r)):
        assert isinstance(fig, go.Figure)
        x, y = _titles(fig)
        assert "[" in x and "[" in y  # units
        assert len(fig.data) >= 2
    ba = figs.bland_altman_plot(r.ankle_force[:, 2], r.ankle_force[:, 2] + 5.0)
    assert any("bias -5.0 N" in (t.name or "") for t in ba.data)
    anim = figs.leg_stick_animation(r, stroke=3, frames=12)
    assert len(anim.frames) == 12
    assert anim.layout.scene.zaxis.title.text == "Z [m]"
    with pytest.raises(ValueError, match="shape"):
        figs.force_components(r, measured=np.zeros((3, 3)))


def test_cli_writes_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sim.json"
    rc = main(
        [
            "simulate",
            "--model",
            "2",
            "--preset",
            "field",
            "--strokes",
            "2",
            "--set",
            "mu=0.04",
            "--json",
            str(out),
        ]
    )
    assert rc == 0
    data = json.loads(out.read_text())
    assert data["summary"]["params"]["mu"] == 0.04
    assert np.asarray(data["arrays"]["q"]).shape[1] == 18
    assert "mean travel speed" in capsys.readouterr().out
    assert main(["simulate", "--set", "mu"]) == 2
    assert "KEY=VALUE" in capsys.readouterr().err
