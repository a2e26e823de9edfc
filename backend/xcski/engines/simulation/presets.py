"""Parameter presets and their validation.

``thesis``: Tables 2.2/2.3 (model 1) and 3.1 (model 2) exactly, with the thesis's prescribed track
height z(t) (eq. 2.13) for model 1.
``field``: the same athlete and technique, but ski–snow friction and drag area from measurements:
μ = 0.03, mid-range of the 0.02–0.05 gliding range of polyethylene on snow (Colbeck 1992, CRREL
Monograph 92-2; Buhl et al. 2001), and cd·A = 0.27 m², the semi-squat drag area of Spring et al. (1988,
"Drag area of a cross-country skier", Int J Sport Biomech 4:103–113).  The thesis's μ = 0.15 implies
≈ 6.4 W/kg spent on friction alone at 4.36 m/s, about twice an elite race-mean power (3.35 W/kg,
Front Physiol 2018, doi 10.3389/fphys.2018.01631).  Terrain is height over distance, z(s), flat unless
``slope_deg`` is set.
"""

from __future__ import annotations

import math
from typing import Any

from xcski.engines.simulation.yeadon_inertia import yeadon_mass

G = 9.81

_COMMON: dict[str, Any] = {
    "mass": 80.0,  # kg, Table 2.2
    "height": 1.83,  # m
    "sex": "male",
    "ski_mass": 12.0 / G,  # one ski + binding: half of the 24 N pair (Table 2.2)
    "ski_length": 1.86,
    "shank_length": 0.4489,  # m, measured (Table 2.2)
    "thigh_length": 0.4288,
    "rho": 1.316,  # kg/m³ at −5 °C
    "g": G,
    "normal_force": None,  # None → body weight incl. ski (eq. 2.23: "approximated to the body weight")
    "friction_eps": 0.01,  # m/s, tanh regularisation of the Coulomb law at rest (notes §1.2 point 6)
    "alpha": 10.0,  # Baumgarte α = β (critical damping ζ = 1, ω₀ = 10 s⁻¹; notes §4.1)
    "beta": 10.0,
    "method": "DOPRI5",  # compiled Dormand–Prince 5(4) (integrator.py); or any solve_ivp method
    "rtol": 1e-8,
    "atol": 1e-10,
    "max_step": 0.02,
    "output_rate": 200.0,  # Hz of the returned time series
    "inertia_scale": 1.0,
    # Yeadon (1990) model: a yeadon measurement file path or dict of the 95 measurements [m]; None → de Leva
    "yeadon_measurements": None,
    "slope_deg": 0.0,  # terrain z(s) grade (used when terrain == "slope")
    "height_rise": 0.14,  # m per stroke, eq. 2.13 (used when terrain == "thesis")
    "force_harmonics": None,  # None → fewest reaching force_r2 (Fintelman: by fit quality)
    "force_r2": 0.999,
    "max_harmonics": 10,
    "angle_harmonics": None,  # leg-angle laws of model 2, same rule
    "angle_r2": 0.9999,
    # model 1 leg laws (eqs. 2.15, 2.16, 2.20; yaw fixed along the ski, eq. 2.19)
    "roll_range_deg": [0.0, 45.0],
    "pitch_range_deg": [-20.0, 20.0],
    "extension_range": [0.5, 0.9],
    "leg_yaw_deg": 0.0,
}

PRESETS: dict[str, dict[int, dict[str, Any]]] = {
    "thesis": {
        1: {
            "mu": 0.15,
            "cd": 0.5,
            "frontal_area": None,
            "skating_angle_deg": 14.3,
            "stroke_time": 0.59,
            "terrain": "thesis",
            "v0": 4.36,
        },
        2: {
            "mu": 0.15,
            "cd": 1.0,
            "frontal_area": None,
            "skating_angle_deg": 16.5,
            "stroke_time": 0.55,
            "terrain": "thesis",
            "v0": 4.36,
        },
    },
    "field": {
        1: {
            "mu": 0.03,
            "cd": 1.0,
            "frontal_area": 0.27,
            "skating_angle_deg": 14.3,
            "stroke_time": 0.59,
            "terrain": "slope",
            "v0": 4.83,
        },
        2: {
            "mu": 0.03,
            "cd": 1.0,
            "frontal_area": 0.27,
            "skating_angle_deg": 16.5,
            "stroke_time": 0.55,
            "terrain": "slope",
            "v0": 4.83,
        },
    },
}

_POSITIVE = (
    "mass",
    "height",
    "ski_mass",
    "ski_length",
    "rho",
    "g",
    "friction_eps",
    "stroke_time",
    "rtol",
    "atol",
    "max_step",
    "output_rate",
    "inertia_scale",
    "cd",
)
_NONNEG = ("mu", "alpha", "beta", "v0")
METHODS = ("DOPRI5", "RK45", "DOP853", "RK23", "Radau", "BDF", "LSODA")


def resolve_params(model: int, preset: str, strokes: int, overrides: dict[str, Any] | None) -> dict[str, Any]:
    """Every value used by a run, JSON-serialisable; raises ValueError naming a bad key or value."""
    if model not in (1, 2):
        raise ValueError(f"model must be 1 or 2, got {model!r}")
    if preset not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {preset!r}")
    if not isinstance(strokes, int) or isinstance(strokes, bool) or strokes < 1:
        raise ValueError(f"strokes must be a positive integer, got {strokes!r}")
    params: dict[str, Any] = dict(_COMMON)
    params.update(PRESETS[preset][model])
    params.update({"model": model, "preset": preset, "strokes": strokes})
    for key, value in (overrides or {}).items():
        if key not in params or key in ("model", "preset", "strokes"):
            raise ValueError(
                f"unknown override {key!r}; allowed: "
                f"{sorted(k for k in params if k not in ('model', 'preset', 'strokes'))}"
            )
        params[key] = value
    for key in _POSITIVE:
        v = params[key]
        if not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ValueError(f"parameter {key!r} must be a positive number, got {v!r}")
    for key in _NONNEG:
        v = params[key]
        if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
            raise ValueError(f"parameter {key!r} must be a non-negative number, got {v!r}")
    if params["terrain"] not in ("thesis", "slope"):
        raise ValueError(
            f"terrain must be 'thesis' (z(t), eq. 2.13) or 'slope' (z(s)), got {params['terrain']!r}"
        )
    if params["method"] not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {params['method']!r}")
    if not -30.0 <= float(params["slope_deg"]) <= 30.0:
        raise ValueError(f"slope_deg must lie within ±30°, got {params['slope_deg']!r}")
    if not 0.0 <= float(params["skating_angle_deg"]) < 60.0:
        raise ValueError(f"skating_angle_deg must lie in [0, 60)°, got {params['skating_angle_deg']!r}")
    for key in ("roll_range_deg", "pitch_range_deg", "extension_range"):
        v = params[key]
        if not (isinstance(v, (list, tuple)) and len(v) == 2):
            raise ValueError(f"{key} must be a pair [start, end], got {v!r}")
        params[key] = [float(v[0]), float(v[1])]
    if params["frontal_area"] is not None and not float(params["frontal_area"]) > 0:
        raise ValueError(f"frontal_area must be positive, got {params['frontal_area']!r}")
    ym = params["yeadon_measurements"]
    if ym is not None:
        if isinstance(ym, dict):
            params["yeadon_measurements"] = {str(k): float(v) for k, v in ym.items()}
        elif not isinstance(ym, str):
            raise ValueError(
                f"yeadon_measurements must be a file path or a dict of measurements, got {type(ym).__name__}"
            )
        if "mass" not in (overrides or {}):  # the skier's mass is Yeadon's unless given (then rescaled)
            params["mass"] = yeadon_mass(params["yeadon_measurements"])
    return params
