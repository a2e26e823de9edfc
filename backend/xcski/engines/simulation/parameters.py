"""The one parameter table of the simulation: name, unit, range, meaning, where it applies.

Every entry is used by :func:`presets.resolve_params` (so by ``simulate``), by :func:`reduced.what_if`
and the sweep (the ``what_if`` flag and the range), by the job's parameter validation at submission (the
API answers 422 naming the key and its range) and by the page's sliders and forms (``as_json``).

``recalibrates``: the bundled synthetic reference stroke (not a measurement) is scaled once so that it is
a steady stroke at the preset's start speed (api.py).  Only the parameters flagged here enter that
calibration; every other change (μ, drag, mass, slope, skating angle, start speed, ...) acts on the same
push in newtons, so ``simulate`` with a changed value and ``what_if`` on the base run answer the same
question: the same athlete's force profile under other conditions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

MODELS = (1, 2)
PRESET_NAMES = ("thesis", "field")


@dataclass(frozen=True)
class Parameter:
    name: str
    unit: str
    description: str
    lo: float | None = None  # inclusive bounds of a number; None: no bound on that side
    hi: float | None = None
    lo_open: bool = False  # True: the lower bound itself is refused (a positive quantity)
    kind: str = "number"  # number | integer | choice | pair | measurements
    choices: tuple[str, ...] = ()
    optional: bool = False  # None is accepted (then a documented default applies)
    models: tuple[int, ...] = MODELS
    terrains: tuple[str, ...] = ("thesis", "slope")
    recalibrates: bool = False
    what_if: bool = False

    def range_text(self) -> str:
        if self.kind == "choice":
            return "one of " + ", ".join(self.choices)
        if self.kind == "pair":
            return "a pair [start, end]"
        if self.kind == "measurements":
            return "a Yeadon measurement file path or a dict of the 95 measurements"
        lo = "" if self.lo is None else f"{self.lo:g}"
        hi = "" if self.hi is None else f"{self.hi:g}"
        unit = f" {self.unit}" if self.unit else ""
        if self.lo is not None and self.hi is not None:
            left = "(" if self.lo_open else "["
            return f"{left}{lo}, {hi}]{unit}"
        if self.lo is not None:
            return f"{'>' if self.lo_open else '≥'} {lo}{unit}"
        return f"≤ {hi}{unit}"

    def check(self, value: Any) -> Any:
        """The value as used, or ValueError naming the parameter and its range."""
        if value is None and self.optional:
            return None
        what = "a"
        if self.kind in ("number", "integer") and self.lo == 0:
            what = "a positive" if self.lo_open else "a non-negative"
        noun = {
            "number": "number in ",
            "integer": "integer in ",
            "choice": "",
            "pair": "",
            "measurements": "",
        }
        where = (
            f"parameter {self.name!r} must be {what + ' ' + noun[self.kind] if noun[self.kind] else ''}"
            f"{self.range_text()} ({self.description}), got {value!r}"
        )
        if self.kind == "choice":
            if value not in self.choices:
                raise ValueError(where)
            return value
        if self.kind == "pair":
            if not (isinstance(value, (list, tuple)) and len(value) == 2):
                raise ValueError(where)
            try:
                pair = [float(value[0]), float(value[1])]
            except (TypeError, ValueError):
                raise ValueError(where) from None
            if not all(math.isfinite(v) for v in pair):
                raise ValueError(where)
            return pair
        if self.kind == "measurements":
            if isinstance(value, dict):
                return {str(k): float(v) for k, v in value.items()}
            if not isinstance(value, str):
                raise ValueError(where)
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(where)
        if self.kind == "integer" and not float(value).is_integer():
            raise ValueError(where)
        v = float(value)
        if not math.isfinite(v):
            raise ValueError(where)
        if self.lo is not None and (v < self.lo or (self.lo_open and v == self.lo)):
            raise ValueError(where)
        if self.hi is not None and v > self.hi:
            raise ValueError(where)
        return int(v) if self.kind == "integer" else value

    def as_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "unit": self.unit,
            "description": self.description,
            "min": self.lo,
            "max": self.hi,
            "range": self.range_text(),
            "kind": self.kind,
            "choices": list(self.choices),
            "models": list(self.models),
            "terrains": list(self.terrains),
            "recalibrates": self.recalibrates,
            "what_if": self.what_if,
        }


_P = Parameter
# how to compute: the calibration runs with the same numerics
NUMERICS: dict[str, Any] = {"recalibrates": True}

PARAMETERS: dict[str, Parameter] = {
    p.name: p
    for p in (
        # the athlete
        _P("mass", "kg", "body mass", 15.0, 250.0, what_if=True),
        _P("height", "m", "body height", 0.5, 2.6),
        _P("sex", "", "sex of the de Leva (1996) segment table", kind="choice", choices=("male", "female")),
        _P("ski_mass", "kg", "mass of one ski with binding", 0.0, 20.0, lo_open=True),
        _P("ski_length", "m", "ski length", 0.5, 3.0),
        _P("shank_length", "m", "lower-leg length, ankle to knee", 0.2, 0.8),
        _P("thigh_length", "m", "upper-leg length, knee to hip", 0.2, 0.8),
        _P("yeadon_measurements", "", "Yeadon (1990) body measurements", kind="measurements", optional=True),
        _P("inertia_scale", "", "factor on every segment inertia tensor", 0.0, 100.0, lo_open=True),
        # snow, air and terrain
        _P("mu", "", "ski–snow friction coefficient μ (eq. 2.23)", 0.0, 1.0, what_if=True),
        _P("cd", "", "drag coefficient cd (eq. 2.25)", 0.0, 3.0, lo_open=True),
        _P(
            "frontal_area",
            "m²",
            "frontal area A (eq. 2.25); none: from the body height",
            0.0,
            3.0,
            lo_open=True,
            optional=True,
        ),
        # cd·A as one number: resolve_params sets cd = 1 and A = cd·A
        _P("cd_a", "m²", "drag area cd·A (eq. 2.25)", 0.0, 3.0, what_if=True),
        _P("rho", "kg/m³", "air density", 0.5, 2.0),
        _P("g", "m/s²", "gravitational acceleration", 9.7, 9.9),
        _P(
            "normal_force",
            "N",
            "snow normal force in the friction law; none: the body weight (eq. 2.23)",
            0.0,
            10000.0,
            optional=True,
        ),
        _P("friction_eps", "m/s", "tanh regularisation speed of Coulomb friction", 0.0, 1.0, lo_open=True),
        _P(
            "terrain",
            "",
            "terrain: 'thesis' track height z(t) (eq. 2.13) or 'slope' height over distance z(s)",
            kind="choice",
            choices=("thesis", "slope"),
        ),
        _P(
            "slope_deg",
            "°",
            "terrain grade of z(s) (uphill positive)",
            -30.0,
            30.0,
            terrains=("slope",),
            what_if=True,
        ),
        _P(
            "height_rise",
            "m",
            "rise of the thesis's z(t) per stroke (eq. 2.13)",
            -1.0,
            1.0,
            terrains=("thesis",),
        ),
        # technique and inputs
        _P("skating_angle_deg", "°", "skating angle of the gliding ski", 0.0, 60.0, what_if=True),
        _P(
            "stroke_time",
            "s",
            "stroke duration of the synthetic reference stroke",
            0.2,
            3.0,
            recalibrates=True,
        ),
        _P("v0", "m/s", "start speed of the recorded run", 0.0, 15.0),
        _P("leg_yaw_deg", "°", "yaw of the leg against the ski (eq. 2.19)", -45.0, 45.0),
        _P(
            "roll_range_deg",
            "°",
            "leg roll law of model 1, start and end (eq. 2.15)",
            kind="pair",
            models=(1,),
        ),
        _P(
            "pitch_range_deg",
            "°",
            "leg pitch law of model 1, start and end (eq. 2.16)",
            kind="pair",
            models=(1,),
        ),
        _P(
            "extension_range",
            "m",
            "leg extension law of model 1, start and end (eq. 2.20)",
            kind="pair",
            models=(1,),
        ),
        _P(
            "force_harmonics",
            "",
            "Fourier harmonics of the force fit; none: by fit quality",
            0,
            12,
            kind="integer",
            optional=True,
        ),
        _P("force_r2", "", "R² target of the force fit", 0.0, 1.0, lo_open=True),
        _P("max_harmonics", "", "most harmonics of any fit", 0, 12, kind="integer"),
        _P(
            "angle_harmonics",
            "",
            "Fourier harmonics of model 2's leg-angle fits; none: by fit quality",
            0,
            12,
            kind="integer",
            optional=True,
            models=(2,),
        ),
        _P("angle_r2", "", "R² target of model 2's leg-angle fits", 0.0, 1.0, lo_open=True, models=(2,)),
        # numerics
        _P("alpha", "1/s", "Baumgarte α (eq. 2.29)", 0.0, 1000.0, **NUMERICS),
        _P("beta", "1/s", "Baumgarte β (eq. 2.29)", 0.0, 1000.0, **NUMERICS),
        _P(
            "method",
            "",
            "integrator",
            kind="choice",
            choices=("DOPRI5", "RK45", "DOP853", "RK23", "Radau", "BDF", "LSODA"),
            **NUMERICS,
        ),
        _P("rtol", "", "relative integration tolerance", 0.0, 1e-2, lo_open=True, **NUMERICS),
        _P("atol", "", "absolute integration tolerance", 0.0, 1e-2, lo_open=True, **NUMERICS),
        _P("max_step", "s", "largest integration step", 0.0, 1.0, lo_open=True, **NUMERICS),
        _P("output_rate", "Hz", "rate of the returned time series", 10.0, 20000.0, **NUMERICS),
    )
}

WHAT_IF_KEYS = tuple(k for k, p in PARAMETERS.items() if p.what_if)


def refusal(name: str, model: int, terrain: str) -> str | None:
    """Why ``name`` cannot be set for this model and terrain, or None when it can."""
    p = PARAMETERS.get(name)
    if p is None:
        return f"unknown parameter {name!r}; allowed: {sorted(PARAMETERS)}"
    if model not in p.models:
        return (
            f"parameter {name!r} ({p.description}) exists for model {' and '.join(map(str, p.models))} only"
        )
    if terrain not in p.terrains:
        reason = {
            "slope_deg": "a grade needs terrain 'slope' (height over distance z(s): preset 'field', or "
            "overrides terrain); on the thesis's z(t) terrain the height is prescribed in time and does no "
            "work on the glide (notes §0 point 3)",
            "height_rise": "it is the thesis's z(t) law; on terrain 'slope' the height is z(s) = grade·s",
        }.get(name, f"it applies to terrain {', '.join(p.terrains)} only")
        return f"parameter {name!r} cannot be set on terrain {terrain!r}: {reason}"
    return None


def table_json() -> list[dict[str, Any]]:
    return [p.as_json() for p in PARAMETERS.values()]
