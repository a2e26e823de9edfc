"""Amplitude and timing, separated: time registration of cycles to a baseline (thesis ch. 4, extended).

Why — full DTW (thesis §4.1) is free to warp, so where the signal changes fast (the swing phase of a knee
or foot angle) it explains an amplitude change as a time shift: a +20° bump in swing barely moves the
DTW distance and leaves < 1° of local deviation.  A coach needs both answers apart: *did the angle
change* (amplitude, in the signal's units) and *did it happen earlier or later* (timing, % of cycle).

How — every cycle is put on the phase axis u ∈ [0, 1) of its own events (linear time normalisation,
100 points, Winter 2009 *Biomechanics and Motor Control of Human Movement* §1.3), then *registered*: a
warp h(u) of its phase is fitted so that x(h(u)) matches the template T(u).  The warp is what moved in
time (timing shift h(u) − u, fraction of the cycle), what is left, x(h(u)) − T(u), is the amplitude
deviation.  The warp must be too stiff to explain a local bump, yet free enough to follow a real
change of timing.  Three registrations are provided (compared in ``benchmarks/amplitude_timing_bench.py``):

* ``"linear"`` — no warp, h(u) = u (time normalisation only; the clinical gait-curve default).  Sees
  every amplitude change, but calls any timing change an amplitude change.
* ``"landmark"`` (default) — landmark registration (Kneip & Gasser 1992, *Ann. Statist.* 20:1266):
  the warp is piecewise linear through the cycle's events and interior landmarks — its main extremum
  (``peak``: max or min, searched within ±``search`` of the template's) and any event phases given (e.g.
  toe-off, pole lift).  Timing comes only from where those landmarks are, so no bump between them can be
  explained as a shift; the amplitude is read off the registered cycle.
* ``"smooth"`` — penalised smooth monotone warp (Ramsay & Li 1998, *J. R. Statist. Soc. B*
  60:351; Ramsay & Silverman 2005, *Functional Data Analysis* ch. 7):
  h(u) = u + Σ_{k=1..K} c_k sin(kπu) / (kπ), K = ``n_basis`` (default 4), which keeps both events fixed
  (h(0) = 0, h(1) = 1) and is monotone when Σ|c_k| < 1 (h'(u) = 1 + Σ c_k cos(kπu) > 0; enforced by the
  bounds |c_k| ≤ 0.9/K).  c minimises Σ_u (x(h(u)) − T(u))² / P + λ σ_T² Σ_k (k c_k)², a least-squares
  fit with a roughness penalty (``penalty`` = λ); the lowest warp feature is 1/(2K) of the cycle, wider
  than a local bump, so the bump stays in the amplitude.
* ``"ddtw"`` — derivative DTW (Keogh & Pazzani 2001, *Proc. SIAM SDM*): DTW of the local slopes
  (their eq. D(q_i) = ((q_i − q_{i−1}) + (q_{i+1} − q_{i−1})/2) / 2) in a narrow Sakoe–Chiba band
  (``band`` of the cycle; Sakoe & Chiba 1978), the path averaged per template point and smoothed into a
  monotone warp.  The band bounds how much of an amplitude change a shift can absorb.

Template — the cross-sectional mean of the registered members, re-registered a few times (Procrustes
iteration, Ramsay & Silverman 2005 §7.3); the baseline's spread per phase is the SD of the members'
amplitude deviations and timing shifts.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, cast, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares

from ..dtw import dtw

__all__ = [
    "REGISTRATIONS",
    "AmplitudeTiming",
    "Registration",
    "amplitude_timing",
    "pool",
    "register",
    "registration_baseline",
    "summarise",
    "time_normalise",
]

FloatArray = NDArray[np.float64]
RegistrationMethod = Literal["linear", "landmark", "smooth", "ddtw"]
REGISTRATIONS: tuple[str, ...] = get_args(RegistrationMethod)


def registration_method(name: str) -> RegistrationMethod:
    """``name`` checked as a registration method (a stored baseline keeps it as a plain string)."""
    if name not in REGISTRATIONS:
        raise ValueError(f"unknown registration method {name!r}; one of {', '.join(REGISTRATIONS)}")
    return cast(RegistrationMethod, name)


POINTS = 100


def _cycle(name: str, c: ArrayLike) -> FloatArray:
    a = np.asarray(c, dtype=np.float64).reshape(-1)
    if a.size < 3:
        raise ValueError(f"{name}: a cycle needs at least 3 samples, got {a.size}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: non-finite value at sample {int(np.argmax(~np.isfinite(a)))}")
    return a


def _phase(points: int) -> FloatArray:
    return np.arange(points) / points


def _extended(x: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The half-open cycle [0, 1) with its end point u = 1 extrapolated from the last step."""
    return np.arange(x.size + 1) / x.size, np.append(x, 2.0 * x[-1] - x[-2])


def time_normalise(cycles: Sequence[ArrayLike], points: int = POINTS) -> FloatArray:
    """Each cycle at the phases u = i / points (linear interpolation on the cycle's own [0, 1))."""
    u = _phase(points)
    out = np.empty((len(cycles), points))
    for k, c in enumerate(cycles):
        g, x = _extended(_cycle(f"cycles[{k}]", c))
        out[k] = np.interp(u, g, x)
    return out


def _warp_basis(u: FloatArray, n_basis: int) -> FloatArray:
    k = np.arange(1, n_basis + 1)[:, None]
    return np.sin(k * np.pi * u[None, :]) / (k * np.pi)  # n_basis × P


def _smooth_warp(g: FloatArray, x: FloatArray, template: FloatArray, n_basis: int, penalty: float
                 ) -> FloatArray:
    u = _phase(template.size)
    basis = _warp_basis(u, n_basis)
    slope = np.diff(x) / np.diff(g)
    scale = float(np.std(template)) or 1.0
    k = np.arange(1, n_basis + 1)
    w = math.sqrt(penalty) * scale * k
    root_p = math.sqrt(template.size)

    def h_of(c: FloatArray) -> FloatArray:
        return np.clip(u + c @ basis, 0.0, 1.0)

    def residual(c: FloatArray) -> FloatArray:
        return np.concatenate(((np.interp(h_of(c), g, x) - template) / root_p, w * c))

    def jacobian(c: FloatArray) -> FloatArray:
        h = h_of(c)
        seg = np.clip(np.searchsorted(g, h, side="right") - 1, 0, slope.size - 1)
        return np.vstack(((slope[seg][:, None] * basis.T) / root_p, np.diag(w)))

    bound = 0.9 / n_basis
    fit = least_squares(residual, np.zeros(n_basis), jac=jacobian, bounds=(-bound, bound), method="trf",
                        x_scale=bound, xtol=1e-10, ftol=1e-10, max_nfev=200)
    return h_of(fit.x)


def _slopes(q: FloatArray) -> FloatArray:
    # Keogh & Pazzani (2001): the average of the left slope and of the slope across the neighbours.
    d = np.empty_like(q)
    d[1:-1] = ((q[1:-1] - q[:-2]) + (q[2:] - q[:-2]) / 2.0) / 2.0
    d[0], d[-1] = d[1], d[-2]
    return d


def _ddtw_warp(g: FloatArray, x: FloatArray, template: FloatArray, band: float) -> FloatArray:
    p = template.size
    u = _phase(p)
    xn = np.interp(u, g, x)
    res = dtw(_slopes(template), _slopes(xn), window=max(1, int(round(band * p))))
    path = res.path
    assert path is not None
    j = np.bincount(path[:, 0], weights=path[:, 1], minlength=p) / np.bincount(path[:, 0], minlength=p)
    h = j / p
    # Smooth (moving average over 5 % of the cycle, the ends pinned at the events) and make monotone.
    half = max(1, p // 40)
    padded = np.concatenate((np.full(half, h[0]), h, np.full(half, 1.0)))
    h = np.convolve(padded, np.ones(2 * half + 1) / (2 * half + 1), mode="valid")
    h[0] = 0.0
    return np.clip(np.maximum.accumulate(h), 0.0, 1.0)


def _peak_phase(u: FloatArray, y: FloatArray, peak: str, centre: float | None, search: float) -> float:
    s = y if peak == "max" else -y
    if centre is not None:
        near = np.abs(u - centre) <= search
        s = np.where(near, s, -np.inf)
    i = int(np.argmax(s))
    # Parabolic refinement through the neighbours: sub-sample landmark phase.
    if 0 < i < u.size - 1 and np.isfinite(s[i - 1]) and np.isfinite(s[i + 1]):
        den = s[i - 1] - 2.0 * s[i] + s[i + 1]
        if den < 0:
            return float(u[i] + 0.5 * (s[i - 1] - s[i + 1]) / den * (u[1] - u[0]))
    return float(u[i])


def _landmark_warp(u: FloatArray, template_marks: FloatArray, cycle_marks: FloatArray) -> FloatArray:
    order = np.argsort(template_marks)
    tm, cm = template_marks[order], cycle_marks[order]
    keep = (tm > 0) & (tm < 1) & (cm > 0) & (cm < 1)
    tm, cm = tm[keep], cm[keep]
    if tm.size and (np.any(np.diff(tm) <= 0) or np.any(np.diff(cm) <= 0)):
        raise ValueError("register: the landmarks of a cycle are not in the template's order")
    return np.interp(u, np.concatenate(([0.0], tm, [1.0])), np.concatenate(([0.0], cm, [1.0])))


def _cycle_marks(u: FloatArray, y: FloatArray, template_marks: FloatArray, given: ArrayLike | None,
                 peak: str, search: float) -> FloatArray:
    marks = [_peak_phase(u, y, peak, float(template_marks[0]), search)]
    if given is not None:
        marks += [float(v) for v in np.asarray(given, dtype=np.float64).reshape(-1)]
    out = np.asarray(marks)
    if out.size != template_marks.size:
        raise ValueError(f"register: {out.size - 1} event landmarks for a cycle, the template has "
                         f"{template_marks.size - 1}")
    return out


@dataclass(frozen=True)
class Registration:
    """Cycles registered to a template on the phase axis ``phase`` (fraction of the cycle, [0, 1)).

    ``registered[k]`` = x_k(h_k(u)); ``amplitude[k]`` = registered − template (signal units);
    ``timing[k]`` = h_k(u) − u (fraction of the cycle; > 0: cycle k reaches this point of the template's
    cycle later)."""

    phase: FloatArray
    template: FloatArray
    warps: FloatArray
    registered: FloatArray
    method: str
    # Landmark registration: the template's landmark phases (peak first, then the events) and each
    # cycle's (cycles × landmarks); empty for the other methods.
    template_landmarks: FloatArray = field(default_factory=lambda: np.zeros(0))
    landmarks: FloatArray = field(default_factory=lambda: np.zeros((0, 0)))

    @property
    def amplitude(self) -> FloatArray:
        return self.registered - self.template

    def to_dict(self) -> dict[str, Any]:
        return {"phase": self.phase.tolist(), "template": self.template.tolist(),
                "warps": self.warps.tolist(), "registered": self.registered.tolist(), "method": self.method,
                "template_landmarks": self.template_landmarks.tolist(), "landmarks": self.landmarks.tolist()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Registration:
        try:
            return cls(phase=np.asarray(d["phase"], dtype=np.float64),
                       template=np.asarray(d["template"], dtype=np.float64),
                       warps=np.asarray(d["warps"], dtype=np.float64),
                       registered=np.asarray(d["registered"], dtype=np.float64), method=str(d["method"]),
                       template_landmarks=np.asarray(d.get("template_landmarks", []), dtype=np.float64),
                       landmarks=np.asarray(d.get("landmarks", []), dtype=np.float64))
        except KeyError as exc:
            raise ValueError(f"serialised registration lacks the field {exc.args[0]!r}") from None

    @property
    def timing(self) -> FloatArray:
        return self.warps - self.phase


def register(cycles: Sequence[ArrayLike], template: ArrayLike, *, method: RegistrationMethod = "landmark",
             n_basis: int = 4, penalty: float = 0.01, band: float = 0.05, peak: str = "max",
             search: float = 0.1, template_landmarks: ArrayLike | None = None,
             events: Sequence[ArrayLike] | None = None) -> Registration:
    """Register each cycle to ``template`` (values at the phases i / P) — see the module docstring.

    Landmark options: ``template_landmarks`` (peak phase first, then event phases; default: the template's
    own peak) and ``events[k]`` (cycle k's event phases, e.g. toe-off as a fraction of the cycle)."""
    if method not in REGISTRATIONS:
        raise ValueError(f"register: method must be one of {', '.join(REGISTRATIONS)}, got {method!r}")
    tpl = _cycle("template", template)
    if n_basis < 1:
        raise ValueError(f"register: n_basis must be >= 1, got {n_basis}")
    if not (penalty >= 0 and math.isfinite(penalty)):
        raise ValueError(f"register: penalty must be a finite number >= 0, got {penalty}")
    if not 0 < band <= 1:
        raise ValueError(f"register: band must be in (0, 1], got {band}")
    if peak not in ("max", "min"):
        raise ValueError(f"register: peak must be 'max' or 'min', got {peak!r}")
    if events is not None and len(events) != len(cycles):
        raise ValueError(f"register: {len(events)} event lists for {len(cycles)} cycles")
    u = _phase(tpl.size)
    tmarks = (np.asarray(template_landmarks, dtype=np.float64).reshape(-1) if template_landmarks is not None
              else np.array([_peak_phase(u, tpl, peak, None, search)]))
    warps = np.empty((len(cycles), tpl.size))
    regs = np.empty_like(warps)
    marks = np.empty((len(cycles), tmarks.size)) if method == "landmark" else np.zeros((0, 0))
    for k, c in enumerate(cycles):
        g, x = _extended(_cycle(f"cycles[{k}]", c))
        if method == "linear":
            h = u
        elif method == "landmark":
            marks[k] = _cycle_marks(u, np.interp(u, g, x), tmarks, None if events is None else events[k],
                                    peak, search)
            h = _landmark_warp(u, tmarks, marks[k])
        elif method == "smooth":
            h = _smooth_warp(g, x, tpl, n_basis, penalty)
        else:
            h = _ddtw_warp(g, x, tpl, band)
        warps[k] = h
        regs[k] = np.interp(h, g, x)
    return Registration(phase=u, template=tpl, warps=warps, registered=regs, method=method,
                        template_landmarks=tmarks if method == "landmark" else np.zeros(0), landmarks=marks)


def registration_baseline(cycles: Sequence[ArrayLike], *, method: RegistrationMethod = "landmark",
                          points: int = POINTS, iterations: int = 3, **options: Any) -> Registration:
    """Template for registration: the mean of the time-normalised members, then ``iterations`` times the
    mean of the members registered to the current template (Procrustes iteration; for landmarks: to the
    members' mean landmark phases, the structural mean of Kneip & Gasser).  Returns the members' final
    registration, whose template is the baseline's."""
    if len(cycles) < 2:
        raise ValueError(f"registration_baseline: need at least 2 cycles, got {len(cycles)}")
    template = time_normalise(cycles, points).mean(axis=0)
    reg = register(cycles, template, method=method, **options)
    for _ in range(iterations if method != "linear" else 0):
        if method == "landmark":
            options = {**options, "template_landmarks": reg.landmarks.mean(axis=0)}
        reg = register(cycles, reg.registered.mean(axis=0), method=method, **options)
    return reg


@dataclass(frozen=True)
class AmplitudeTiming:
    """A session against a baseline, per phase of the cycle (``phase``, fraction of the cycle).

    ``amplitude`` / ``timing`` — per compared cycle (rows); ``amplitude_mean`` / ``timing_mean`` — their
    mean over the session; ``amplitude_sd`` / ``timing_sd`` — the baseline members' spread per phase.
    ``peak_*`` — where the mean amplitude deviation is largest in magnitude (phase, value, and that value
    in baseline SDs)."""

    phase: FloatArray
    template: FloatArray
    amplitude: FloatArray
    timing: FloatArray
    amplitude_mean: FloatArray
    timing_mean: FloatArray
    amplitude_sd: FloatArray
    timing_sd: FloatArray
    peak_phase: float
    peak_amplitude: float
    peak_amplitude_z: float
    peak_timing_phase: float
    peak_timing: float
    method: str

    def to_dict(self) -> dict[str, Any]:
        def clean(v: Any) -> Any:
            if isinstance(v, np.ndarray):
                return [None if not math.isfinite(x) else float(x) for x in v.ravel()] if v.ndim == 1 else \
                    [clean(r) for r in v]
            if isinstance(v, float):
                return v if math.isfinite(v) else None
            return v

        return {k: clean(getattr(self, k)) for k in (
            "phase", "template", "amplitude", "timing", "amplitude_mean", "timing_mean", "amplitude_sd",
            "timing_sd", "peak_phase", "peak_amplitude", "peak_amplitude_z", "peak_timing_phase",
            "peak_timing", "method")}


def amplitude_timing(cycles: Sequence[ArrayLike], members: Registration, **options: Any) -> AmplitudeTiming:
    """Register a session's cycles to the baseline's registration template (``members`` from
    :func:`registration_baseline`, same method and options) and report amplitude and timing per phase."""
    if members.method == "landmark":
        options = {**options, "template_landmarks": members.template_landmarks}
    reg = register(cycles, members.template, method=registration_method(members.method), **options)
    return summarise(reg.phase, reg.template, reg.amplitude, reg.timing,
                     members.amplitude.std(axis=0, ddof=1), members.timing.std(axis=0, ddof=1), reg.method)


def summarise(phase: FloatArray, template: FloatArray, amp: FloatArray, tim: FloatArray, a_sd: FloatArray,
              t_sd: FloatArray, method: str) -> AmplitudeTiming:
    """Session means and the located peaks from per-cycle amplitude and timing rows (also used to pool
    the recordings of one session)."""
    a_mean, t_mean = amp.mean(axis=0), tim.mean(axis=0)
    reg_phase = phase
    i = int(np.argmax(np.abs(a_mean)))
    j = int(np.argmax(np.abs(t_mean)))
    z = float(a_mean[i] / a_sd[i]) if a_sd[i] > 0 else math.nan
    return AmplitudeTiming(
        phase=reg_phase, template=template, amplitude=amp, timing=tim, amplitude_mean=a_mean,
        timing_mean=t_mean, amplitude_sd=a_sd, timing_sd=t_sd, peak_phase=float(reg_phase[i]),
        peak_amplitude=float(a_mean[i]), peak_amplitude_z=z, peak_timing_phase=float(reg_phase[j]),
        peak_timing=float(t_mean[j]), method=method)


def pool(parts: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Several :meth:`AmplitudeTiming.to_dict` results against the same baseline as one (rows pooled)."""
    if not parts or any(not p for p in parts):
        return {}

    def arr(v: Any) -> FloatArray:
        return np.asarray([np.nan if x is None else x for x in v], dtype=np.float64)

    amp = np.vstack([np.asarray(p["amplitude"], dtype=np.float64) for p in parts])
    tim = np.vstack([np.asarray(p["timing"], dtype=np.float64) for p in parts])
    first = parts[0]
    return summarise(arr(first["phase"]), arr(first["template"]), amp, tim, arr(first["amplitude_sd"]),
                     arr(first["timing_sd"]), str(first["method"])).to_dict()
