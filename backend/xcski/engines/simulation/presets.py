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

from typing import Any

from xcski.engines.simulation.parameters import PARAMETERS, refusal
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

METHODS = PARAMETERS["method"].choices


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
    preset_values = dict(params)
    params.update({"model": model, "preset": preset, "strokes": strokes})
    overrides = dict(overrides or {})
    if "cd_a" in overrides:  # the drag area as one number: cd = 1, A = cd·A (eq. 2.25)
        cda = PARAMETERS["cd_a"].check(overrides.pop("cd_a"))
        overrides["cd"] = 1.0
        overrides["frontal_area"] = float(cda) if cda > 0 else 1e-300
    for key, value in overrides.items():
        if key not in preset_values:
            raise ValueError(
                f"unknown override {key!r}; allowed: {sorted([*preset_values, 'cd_a'])} "
                "(see xcski.engines.simulation.parameters)"
            )
        params[key] = value
    for key, value in overrides.items():
        # setting a parameter to the value it already has is no change, whatever the model or terrain
        if value != preset_values[key]:
            why = refusal(key, model, str(params["terrain"]))
            if why is not None:
                raise ValueError(why)
    for key in preset_values:
        params[key] = PARAMETERS[key].check(params[key])
    ym = params["yeadon_measurements"]
    if ym is not None and "mass" not in overrides:  # the skier's mass is Yeadon's unless given (rescaled)
        params["mass"] = yeadon_mass(ym)
    return params
