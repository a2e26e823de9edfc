"""Synthetic pole recordings with exact kinematics, for tests, benchmarks and the demo.

Two generators:

:func:`pendulum_swing`
    The thesis's controlled experiment (§5.4.1): the pole swinging ±15.12° about its fixed tip (30.24°
    travel) with the YEI 3-Space noise floor (gyro 0.03 °/s/√Hz, accelerometer 650 µg/√Hz, §5.4.1) and a
    gyro bias. Closed form in sensor axes: f = [Lθ̈ − g sinθ, 0, g cosθ − Lθ̇²], ω = [0, θ̇, 0].

:func:`pole_session`
    Nordic-walking/double-poling: still period, three taps, cycles of swing → plant (impact) → inverted
    pendulum contact → lift, three taps, still period. Grip and tip IMU (each with its own clock offset,
    drift, bias and noise), an axial force channel, and a ~100-Hz push-button logger with contact bounce on
    its own clock. Known plant (touch-down) and lift instants are returned on the reference (grip) clock.

Pole geometry: sensor z along the pole from tip to grip; orientation R = Ry(θ)·Rx(φ) (sensor → lab,
heading 0), so the true ZYX roll is φ and the true pitch is θ; the sensor x axis points in the direction of
travel when the pole is vertical. Noise σ per sample = density·√(rate/2) (one-sided density).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import BPoly

FloatArray = NDArray[np.float64]
G = 9.80665
GYRO_NOISE_DPS = 0.03  # °/s/√Hz, YEI 3-Space (thesis §5.4.1)
ACC_NOISE_UG = 650.0  # µg/√Hz, YEI 3-Space (thesis §5.4.1)


def _noise_sigma(rate: float) -> tuple[float, float]:
    gyro = np.deg2rad(GYRO_NOISE_DPS) * np.sqrt(rate / 2.0)
    acc = ACC_NOISE_UG * 1e-6 * G * np.sqrt(rate / 2.0)
    return gyro, acc


@dataclass(frozen=True)
class PendulumSwing:
    time: FloatArray
    acc: FloatArray
    gyro: FloatArray
    pitch: FloatArray
    roll: FloatArray
    rate: float
    grip_offset: FloatArray
    amplitude: float
    still: tuple[float, float]

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {"time": self.time, "acc": self.acc, "gyro": self.gyro, "pitch": self.pitch, "roll": self.roll}


def _smoothstep(s: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Quintic 0→1 on [0, 1] with zero 1st and 2nd derivatives at both ends: value, d/ds, d²/ds²."""
    s = np.clip(s, 0.0, 1.0)
    v = s**3 * (10 - 15 * s + 6 * s**2)
    d1 = 30 * s**2 * (1 - s) ** 2
    d2 = 60 * s * (1 - s) * (1 - 2 * s)
    return v, d1, d2


def pendulum_swing(
    rate: float = 100.0,
    duration: float = 60.0,
    still: float = 10.0,
    end_still: float = 5.0,
    amplitude_deg: float = 15.12,
    frequency: float = 1.0,
    length: float = 1.5,
    ramp: float = 2.0,
    gyro_bias_dps: tuple[float, float, float] = (0.5, -0.5, 0.5),
    noise: bool = True,
    seed: int = 0,
) -> PendulumSwing:
    """Inverted pendulum about the fixed tip: θ(t) = A·e(t)·sin(2πf(t − still)) (notes: benchmark motion).

    ``duration`` is the swinging time between the ``still`` period at the start and ``end_still`` at the
    end; e(t) ramps 0→1 over ``ramp`` s at the start and 1→0 at the end.
    """
    if rate <= 0 or duration <= 2 * ramp or still < 0 or end_still < 0:
        raise ValueError("pendulum_swing: need rate > 0, duration > 2·ramp and non-negative still periods")
    n = int(round((still + duration + end_still) * rate))
    t = np.arange(n) / rate
    A = np.deg2rad(amplitude_deg)
    Om = 2 * np.pi * frequency
    tau = t - still
    up, up1, up2 = _smoothstep(tau / ramp)
    dn, dn1, dn2 = _smoothstep((duration - tau) / ramp)
    e = up * dn
    e1 = up1 / ramp * dn - up * dn1 / ramp
    e2 = up2 / ramp**2 * dn - 2 * up1 * dn1 / ramp**2 + up * dn2 / ramp**2
    inside = (tau > 0) & (tau < duration)
    e, e1, e2 = e * inside, e1 * inside, e2 * inside
    s, c = np.sin(Om * tau), np.cos(Om * tau)
    th = A * e * s
    th1 = A * (e1 * s + e * Om * c)
    th2 = A * (e2 * s + 2 * e1 * Om * c - e * Om**2 * s)
    acc = np.column_stack([length * th2 - G * np.sin(th), np.zeros(n), G * np.cos(th) - length * th1**2])
    gyro = np.column_stack([np.zeros(n), th1, np.zeros(n)])
    gyro = gyro + np.deg2rad(np.asarray(gyro_bias_dps, dtype=float))[None, :]
    if noise:
        rng = np.random.default_rng(seed)
        sg, sa = _noise_sigma(rate)
        gyro = gyro + rng.normal(0.0, sg, gyro.shape)
        acc = acc + rng.normal(0.0, sa, acc.shape)
    return PendulumSwing(
        time=t,
        acc=acc,
        gyro=gyro,
        pitch=th,
        roll=np.zeros(n),
        rate=float(rate),
        grip_offset=np.array([0.0, 0.0, length]),
        amplitude=float(A),
        still=(still, end_still),
    )


# ----------------------------------------------------------------------------------------------------------
# Poling session


@dataclass(frozen=True)
class Clock:
    """Local clock of a logger: ``t_ref = alpha·t_local + beta``."""

    alpha: float
    beta: float

    def local(self, t_ref: FloatArray) -> FloatArray:
        return (t_ref - self.beta) / self.alpha

    def ref(self, t_local: FloatArray) -> FloatArray:
        return self.alpha * t_local + self.beta


@dataclass(frozen=True)
class ImuStream:
    time: FloatArray  # local clock, s
    acc: FloatArray
    gyro: FloatArray
    rate: float
    clock: Clock
    offset: FloatArray  # tip → sensor, m, sensor axes


@dataclass(frozen=True)
class PoleSession:
    grip: ImuStream
    tip: ImuStream
    force: FloatArray  # axial force at the grip stream's samples, N (compression positive)
    button_time: FloatArray  # button logger clock, s
    button_state: NDArray[np.int8]
    button_clock: Clock
    button_rate: float
    plant_times: FloatArray  # true touch-down instants (reference clock = grip clock), skiing cycles only
    lift_times: FloatArray
    tap_times: FloatArray  # true tap touch-downs (reference clock), 3 at the start, 3 at the end
    spurious_times: FloatArray  # pole hitting the body during swing (reference clock)
    roll: FloatArray  # truth at grip samples, rad
    pitch: FloatArray
    propulsive_force: FloatArray  # truth, N
    pole_length: float
    info: dict[str, Any] = field(default_factory=dict)

    def analyze_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of ``analyze(grip.acc, grip.gyro, grip.rate, **kw)`` for this session:
        the tip IMU, button and force streams with their own clocks."""
        return dict(
            pole_length=self.pole_length,
            grip_time=self.grip.time,
            tip_acc=self.tip.acc,
            tip_gyro=self.tip.gyro,
            tip_time=self.tip.time,
            tip_offset=self.tip.offset,
            button_time=self.button_time,
            button_state=self.button_state,
            force=self.force,
        )


@dataclass(frozen=True)
class _Contact:
    touch: float
    lift: float
    x: float
    v_touch: tuple[float, float]


def _impact(tau: FloatArray, tau0: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Tip stopping after touch-down: velocity v·(1 + τ/τ0)e^{−τ/τ0} (a Gamma(2, τ0)-shaped deceleration
    pulse peaking at τ0). Returns the displacement, velocity and acceleration factors (multiply by v)."""
    x = np.maximum(tau, 0.0) / tau0
    ex = np.exp(-x)
    d = tau0 * (2.0 - (2.0 + x) * ex)
    v = (1.0 + x) * ex
    a = -(x / tau0) * ex
    return d, v, a


class _TipPath:
    """Piecewise tip trajectory (x forward, z up): holds, swings and planted contacts.

    A swing is a C² quintic from the lift point (at rest) to the next touch-down (arriving with
    ``v_touch``), plus an apex bump 64·h·u³(1 − u)³ in z, plus — right after a lift — a short "kick" whose
    acceleration a·(sin 2πu − 2 sin 4πu) starts from zero with jerk ``lift_jerk`` and leaves no net
    velocity or displacement (the tip being yanked off the snow when the ground reaction vanishes).
    """

    def __init__(
        self,
        contacts: list[_Contact],
        hold: tuple[float, float],
        tau0: float,
        t_end: float,
        lift_jerk: tuple[float, float],
        hover: float,
        apex: float,
        kick_time: float = 0.15,
        lift_time: float | None = None,
    ) -> None:
        self.tau0 = tau0
        self.kick_time = kick_time
        # gentle lift: no kick; the swing leaves the snow with a small initial jerk, so the tip's
        # acceleration grows linearly and reaches 1 g only after ``lift_time`` (forward and up at 45°)
        gentle = None if lift_time is None else G / float(lift_time) * np.array([1.0, 1.0]) / np.sqrt(2.0)
        # kick amplitude per axis from the initial jerk: the third derivative at u = 0 is −6π·a/T
        self.kick = -np.asarray(lift_jerk, dtype=float) * kick_time / (6.0 * np.pi)
        breaks: list[float] = [0.0, hold[0]]
        kinds: list[tuple[str, Any]] = [("hold", (contacts[0].x, hover))]
        prev_p, prev_kick, prev_apex = (contacts[0].x, hover), False, 0.0
        for c in contacts:
            t0 = breaks[-1]
            end_p = (c.x, 0.0)
            start_gentle = gentle is not None and prev_kick
            polys = [
                BPoly.from_derivatives(
                    [t0, c.touch],
                    [
                        [prev_p[i], 0.0, 0.0, float(gentle[i])] if start_gentle else [prev_p[i], 0.0, 0.0],
                        [end_p[i], c.v_touch[i], 0.0],
                    ],
                )
                for i in range(2)
            ]
            kinds.append(
                ("swing", (polys, t0, c.touch, prev_kick and not start_gentle, prev_apex, start_gentle))
            )
            breaks.append(c.touch)
            kinds.append(("contact", c))
            breaks.append(c.lift)
            d, _, _ = _impact(np.array([c.lift - c.touch]), tau0)
            prev_p = (c.x + c.v_touch[0] * d[0], c.v_touch[1] * d[0])
            # taps (short touches) lift off gently; poling contacts end with the kick
            long_contact = (c.lift - c.touch) > 0.1
            prev_kick, prev_apex = long_contact, (apex if long_contact else 0.02)
        end_p = (prev_p[0], hover)
        polys = [
            BPoly.from_derivatives([breaks[-1], hold[1]], [[prev_p[i], 0.0, 0.0], [end_p[i], 0.0, 0.0]])
            for i in range(2)
        ]
        kinds.append(("swing", (polys, breaks[-1], hold[1], False, 0.0, False)))
        breaks.append(hold[1])
        kinds.append(("hold", end_p))
        breaks.append(max(t_end, hold[1] + 1.0))
        self.breaks = np.asarray(breaks)
        self.kinds = kinds

    def eval(self, t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        n = t.size
        p, v, a = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros((n, 2))
        seg = np.clip(np.searchsorted(self.breaks, t, side="right") - 1, 0, len(self.kinds) - 1)
        order = np.argsort(seg, kind="stable")  # sample times are sorted in practice: this is a no-op then
        bounds = np.searchsorted(seg[order], np.arange(len(self.kinds) + 1))
        for k in np.unique(seg):
            m = order[bounds[k] : bounds[k + 1]]
            kind, par = self.kinds[k]
            tt = t[m]
            if kind == "hold":
                p[m] = par
            elif kind == "swing":
                polys, t0, t1, kick, apex, gentle = par
                for i in range(2):
                    p[m, i], v[m, i], a[m, i] = polys[i](tt), polys[i](tt, 1), polys[i](tt, 2)
                T = t1 - t0
                u = (tt - t0) / T
                if gentle:
                    # apex bump c·u⁴(1 − u)³ (peak h at u = 4/7): no jerk at the lift, so the swing's own
                    # initial jerk alone sets how gently the tip leaves the snow
                    c4 = apex / ((4 / 7) ** 4 * (3 / 7) ** 3)
                    p[m, 1] += c4 * u**4 * (1 - u) ** 3
                    v[m, 1] += c4 * (4 * u**3 * (1 - u) ** 3 - 3 * u**4 * (1 - u) ** 2) / T
                    a[m, 1] += (
                        c4 * (12 * u**2 * (1 - u) ** 3 - 24 * u**3 * (1 - u) ** 2 + 6 * u**4 * (1 - u)) / T**2
                    )
                else:
                    # apex bump in z: zero value, slope and curvature at both ends (C²)
                    p[m, 1] += 64 * apex * u**3 * (1 - u) ** 3
                    v[m, 1] += 64 * apex * (3 * u**2 * (1 - u) ** 3 - 3 * u**3 * (1 - u) ** 2) / T
                    a[m, 1] += (
                        64
                        * apex
                        * (6 * u * (1 - u) ** 3 - 18 * u**2 * (1 - u) ** 2 + 6 * u**3 * (1 - u))
                        / T**2
                    )
                if kick:
                    Tk = min(self.kick_time, 0.5 * T)
                    tau = tt - t0
                    w = tau < Tk
                    s = tau[w] / Tk
                    two, four = 2 * np.pi, 4 * np.pi
                    acc_f = np.sin(two * s) - 2 * np.sin(four * s)
                    vel_f = Tk * ((1 - np.cos(two * s)) / two - 2 * (1 - np.cos(four * s)) / four)
                    pos_f = Tk**2 * (
                        (s - np.sin(two * s) / two) / two - 2 * (s - np.sin(four * s) / four) / four
                    )
                    idx = m[w]
                    scale = self.kick * (Tk / self.kick_time)
                    for i in range(2):
                        a[idx, i] += scale[i] * acc_f
                        v[idx, i] += scale[i] * vel_f
                        p[idx, i] += scale[i] * pos_f
            else:
                c: _Contact = par
                d, vv, aa = _impact(tt - c.touch, self.tau0)
                vt = np.asarray(c.v_touch)
                p[m] = np.array([c.x, 0.0])[None, :] + d[:, None] * vt[None, :]
                v[m] = vv[:, None] * vt[None, :]
                a[m] = aa[:, None] * vt[None, :]
        return p, v, a


def _rot(theta: FloatArray, phi: FloatArray) -> FloatArray:
    """R = Ry(θ)·Rx(φ), n×3×3."""
    ct, st, cp, sp = np.cos(theta), np.sin(theta), np.cos(phi), np.sin(phi)
    R = np.empty((theta.size, 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 0, 2] = ct, st * sp, st * cp
    R[:, 1, 0], R[:, 1, 1], R[:, 1, 2] = 0.0, cp, -sp
    R[:, 2, 0], R[:, 2, 1], R[:, 2, 2] = -st, ct * sp, ct * cp
    return R


def pole_session(
    n_cycles: int = 60,
    rate: float = 1000.0,
    button_rate: float = 100.0,
    cycle_time: float = 1.2,
    contact_fraction: float = 0.4,
    pole_length: float = 1.45,
    tip_offset: float = 0.12,
    still: float = 6.0,
    plant_pitch_deg: float = 8.0,
    lift_pitch_deg: float = 42.0,
    roll_deg: float = 6.0,
    speed: float = 2.0,
    touch_speed: float = 0.6,
    impact_time: float = 0.002,
    lift_jerk: tuple[float, float] = (1500.0, 1500.0),
    lift_time: float | None = None,
    force_peak: float = 180.0,
    tip_clock: tuple[float, float] = (1.0 + 60e-6, 0.8),
    button_clock: tuple[float, float] = (1.0 - 350e-6, -1.7),
    bounce: float = 0.004,
    button_stable: int = 2,
    button_latency: tuple[float, float] = (0.0, 0.0),
    ski_delay: float = 0.0,
    spurious_every: int = 15,
    gyro_bias_dps: tuple[float, float, float] = (0.5, -0.5, 0.5),
    tip_gyro_bias_dps: tuple[float, float, float] = (-0.3, 0.4, 0.2),
    noise: bool = True,
    seed: int = 1,
) -> PoleSession:
    """A poling session with known events (see the module docstring). Times in s, angles in degrees in
    the arguments only. ``tip_clock``/``button_clock`` are (alpha, beta) of ``t_ref = alpha·t_local + beta``.
    ``spurious_every``: every k-th swing the pole hits the body (a sharp non-contact peak); 0 disables.

    Snow conditions: ``impact_time`` τ0 (s) is how long the tip takes to stop at touch-down (the
    deceleration pulse peaks τ0 after the touch; 2 ms is a hard track, 10–30 ms soft snow);
    ``lift_time`` (s) makes every poling lift gentle — the tip's acceleration then grows linearly from
    zero and reaches 1 g only after ``lift_time`` (30–60 ms for a pole eased out of the snow) instead of
    the default jerk ``lift_jerk`` kick. ``button_latency`` (press, release) in s delays the push-button's
    closing after the touch and its opening after the lift (switch travel: a constant bias against the
    button, as the thesis's ~7 ms mean difference suggests).

    Both poles: ``ski_delay`` (s, −0.5…0.5) starts the skiing cycles that much later while the taps stay
    where they are (with the same ``seed`` the taps and cycle times are the same draws), so a left session
    and a right one with ``ski_delay=δ`` plant every right pole δ after the left one — δ ≈ 0 double poling,
    δ ≈ T/2 diagonal stride — on a clock both grips share through the taps."""
    if n_cycles < 2 or rate <= 0 or button_rate <= 0 or not 0.1 < contact_fraction < 0.8:
        raise ValueError("pole_session: need n_cycles ≥ 2, positive rates and 0.1 < contact_fraction < 0.8")
    if impact_time <= 0 or (lift_time is not None and lift_time <= 0) or min(button_latency) < 0:
        raise ValueError("pole_session: impact_time and lift_time must be positive, button_latency ≥ 0")
    if not -0.5 <= ski_delay <= 0.5:
        raise ValueError("pole_session: ski_delay must be within ±0.5 s (the taps keep their place)")
    rng = np.random.default_rng(seed)
    contacts: list[_Contact] = []
    taps: list[float] = []
    plants: list[float] = []
    lifts: list[float] = []
    pitch_knots: list[float] = []
    pitch_vals: list[list[float]] = []
    x = 0.0
    tap_pitch = np.deg2rad(4.0)

    def hold_pitch(t: float, th: float) -> None:
        pitch_knots.append(t)
        pitch_vals.append([th, 0.0, 0.0])

    hold_pitch(0.0, tap_pitch)
    hold_pitch(still, tap_pitch)
    t = still + 0.45
    for _ in range(3):  # three taps: short touches of the tip, pole held nearly vertical
        contacts.append(_Contact(t, t + 0.08, x, (0.0, -0.9)))
        taps.append(t)
        t += 0.55 + 0.1 * (rng.random() - 0.5)  # taps by hand: irregular spacing
    t_ski = t + 1.0 + ski_delay
    hold_pitch(t_ski - 0.6, tap_pitch)
    t = t_ski
    th_p, th_l = np.deg2rad(plant_pitch_deg), np.deg2rad(lift_pitch_deg)
    for _ in range(n_cycles):
        T = cycle_time * (1.0 + 0.06 * rng.standard_normal())
        tc = T * contact_fraction * (1.0 + 0.05 * rng.standard_normal())
        p_th = th_p + np.deg2rad(2.0) * rng.standard_normal()
        l_th = th_l + np.deg2rad(3.0) * rng.standard_normal()
        contacts.append(_Contact(t, t + tc, x, (0.25, -touch_speed * (1.0 + 0.1 * rng.standard_normal()))))
        plants.append(t)
        lifts.append(t + tc)
        # pitch rises during the push (grip moving over the planted tip) and swings back in the air
        pitch_knots += [t, t + tc]
        rate_c = (l_th - p_th) / tc
        pitch_vals += [[p_th, 0.6 * rate_c, 0.0], [l_th, 1.2 * rate_c, 0.0]]
        x += speed * T
        t += T
    t_end_ski = t
    hold_pitch(t_end_ski + 0.4, tap_pitch)
    t = t_end_ski + 1.0 - ski_delay
    for _ in range(3):
        contacts.append(_Contact(t, t + 0.08, x, (0.0, -0.9)))
        taps.append(t)
        t += 0.55 + 0.1 * (rng.random() - 0.5)  # taps by hand: irregular spacing
    t_hold = t + 0.3
    hold_pitch(t_hold, tap_pitch)
    t_total = t_hold + still
    hold_pitch(t_total + 1.0, tap_pitch)
    order = np.argsort(pitch_knots)
    pitch_poly = BPoly.from_derivatives(np.asarray(pitch_knots)[order], [pitch_vals[i] for i in order])
    # the tip jumps with the hand on lift; hover height during still holds (pole held just off the snow)
    path = _TipPath(
        contacts, (still, t_hold), impact_time, t_total + 1.0, lift_jerk, 0.04, apex=0.15, lift_time=lift_time
    )

    phi0, phi1, fphi = np.deg2rad(1.0), np.deg2rad(roll_deg), 1.0 / cycle_time
    skiing = (t_ski, t_end_ski)

    def kinematics(tt: FloatArray, r: FloatArray) -> dict[str, FloatArray]:
        th, th1, th2 = pitch_poly(tt), pitch_poly(tt, 1), pitch_poly(tt, 2)
        # roll oscillates only while skiing (smoothly switched on/off over 1 s)
        on, on1, on2 = _smoothstep(tt - skiing[0])
        off, off1, off2 = _smoothstep(skiing[1] - tt)
        env, env1 = on * off, on1 * off - on * off1
        env2 = on2 * off - 2 * on1 * off1 + on * off2
        s, c = np.sin(2 * np.pi * fphi * tt), np.cos(2 * np.pi * fphi * tt)
        w = 2 * np.pi * fphi
        ph = phi0 + phi1 * env * s
        ph1 = phi1 * (env1 * s + env * w * c)
        ph2 = phi1 * (env2 * s + 2 * env1 * w * c - env * w * w * s)
        R = _rot(th, ph)
        ct, st = np.cos(th), np.sin(th)
        w_lab = np.column_stack([ph1 * ct, th1, -ph1 * st])
        a_lab = np.column_stack([ph2 * ct - ph1 * th1 * st, th2, -ph2 * st - ph1 * th1 * ct])
        p, v, a = path.eval(tt)
        a_tip = np.column_stack([a[:, 0], np.zeros(tt.size), a[:, 1]])
        rl = np.einsum("nij,j->ni", R, r)
        acc_lab = a_tip + np.cross(a_lab, rl) + np.cross(w_lab, np.cross(w_lab, rl))
        f_lab = acc_lab + np.array([0.0, 0.0, G])[None, :]
        f_b = np.einsum("nji,nj->ni", R, f_lab)
        w_b = np.einsum("nji,nj->ni", R, w_lab)
        return {"f": f_b, "w": w_b, "pitch": th, "roll": ph, "R": R}

    r_grip = np.array([0.0, 0.0, pole_length])
    r_tip = np.array([0.0, 0.0, tip_offset])
    sg, sa = _noise_sigma(rate)
    gclk = Clock(1.0, 0.0)
    t_grip = np.arange(int(round(t_total * rate))) / rate
    # spurious peaks: the pole hits the body mid-swing — a sharp, short jolt (1.5-ms rise) at the grip only
    spur = (
        [0.5 * (lifts[i] + plants[i + 1]) for i in range(spurious_every - 1, n_cycles - 1, spurious_every)]
        if spurious_every > 0
        else []
    )
    jolt_dir = np.array([0.8, 0.6, 0.0])
    jolt_amp = 2.2 * touch_speed / (0.0015 * np.e)

    def jolts(tt: FloatArray) -> FloatArray:
        out = np.zeros((tt.size, 3))
        for ts in spur:  # each pulse has decayed to e^-65 after 0.1 s: only that window is touched
            w = slice(int(np.searchsorted(tt, ts)), int(np.searchsorted(tt, ts + 0.1)))
            x = (tt[w] - ts) / 0.0015
            out[w] += (jolt_amp * x * np.exp(1 - x))[:, None] * jolt_dir[None, :]
        return out

    def sensor(tt: FloatArray, r: FloatArray, with_jolts: bool) -> dict[str, FloatArray]:
        """What an IMU sampling at ``rate`` reports: the kinematics averaged over each sample period
        (a delay-free anti-aliasing filter, evaluated on a ≥ 1 kHz sub-grid), so that impacts shorter than
        the sample period are smeared as in a real sensor instead of being missed between samples."""
        q = int(np.ceil(1000.0 / rate))
        if q <= 1:
            out = kinematics(tt, r)
            if with_jolts:
                out["f"] = out["f"] + jolts(tt)
            return out
        offs = (np.arange(q) - 0.5 * (q - 1)) / (q * rate)
        t_fine = (tt[:, None] + offs[None, :]).reshape(-1)
        fine = kinematics(t_fine, r)
        f_fine = fine["f"] + jolts(t_fine) if with_jolts else fine["f"]
        out = kinematics(tt, r)  # angles and R at the sample instants
        out["f"] = f_fine.reshape(tt.size, q, 3).mean(axis=1)
        out["w"] = fine["w"].reshape(tt.size, q, 3).mean(axis=1)
        return out

    kg = sensor(t_grip, r_grip, True)
    tclk = Clock(*tip_clock)
    t_tip_local = np.arange(int(round(tclk.local(np.array([t_total]))[0] * rate))) / rate
    kt = sensor(tclk.ref(t_tip_local), r_tip, False)

    acc_g, gyr_g = kg["f"].copy(), kg["w"] + np.deg2rad(np.asarray(gyro_bias_dps))[None, :]
    acc_t, gyr_t = kt["f"].copy(), kt["w"] + np.deg2rad(np.asarray(tip_gyro_bias_dps))[None, :]
    if noise:
        gyr_g = gyr_g + rng.normal(0, sg, gyr_g.shape)
        acc_g = acc_g + rng.normal(0, sa, acc_g.shape)
        gyr_t = gyr_t + rng.normal(0, sg, gyr_t.shape)
        acc_t = acc_t + rng.normal(0, sa, acc_t.shape)

    # axial force (half-sine during each skiing contact) and the true propulsive component F·(R ẑ)_x
    force = np.zeros(t_grip.size)
    for tp, tl in zip(plants, lifts, strict=True):
        m = slice(int(np.searchsorted(t_grip, tp)), int(np.searchsorted(t_grip, tl)))
        force[m] = force_peak * np.sin(np.pi * (t_grip[m] - tp) / (tl - tp))
    prop = force * kg["R"][:, 0, 2]
    if noise:
        force = force + rng.normal(0, 1.0, force.size)

    # push-button logger: closed while the tip touches the ground, bouncing after every edge
    bclk = Clock(*button_clock)
    n_b = int(round(bclk.local(np.array([t_total]))[0] * button_rate))
    tb_local = np.arange(n_b) / button_rate
    tb = bclk.ref(tb_local)
    edges_on = np.array([c.touch for c in contacts]) + button_latency[0]
    edges_off = np.array([c.lift for c in contacts]) + button_latency[1]
    k_on = np.searchsorted(edges_on, tb, side="right") - 1
    state = (k_on >= 0) & (tb < edges_off[np.maximum(k_on, 0)])
    all_edges = np.sort(np.concatenate([edges_on, edges_off]))
    k_e = np.searchsorted(all_edges, tb, side="right") - 1
    since = tb - all_edges[np.maximum(k_e, 0)]
    bouncing = (k_e >= 0) & (since < bounce)
    flips = bouncing & (rng.random(n_b) < 0.5)
    state = np.where(flips, ~state, state).astype(np.int8)

    return PoleSession(
        grip=ImuStream(t_grip, acc_g, gyr_g, float(rate), gclk, r_grip),
        tip=ImuStream(t_tip_local, acc_t, gyr_t, float(rate), tclk, r_tip),
        force=force,
        button_time=tb_local,
        button_state=state,
        button_clock=bclk,
        button_rate=float(button_rate),
        plant_times=np.asarray(plants),
        lift_times=np.asarray(lifts),
        tap_times=np.asarray(taps),
        spurious_times=np.asarray(spur),
        roll=kg["roll"],
        pitch=kg["pitch"],
        propulsive_force=prop,
        pole_length=float(pole_length),
        info={
            "skiing": skiing,
            "still": still,
            "button_stable": button_stable,
            "bounce_s": bounce,
            "button_latency_s": tuple(float(x) for x in button_latency),
            "impact_time_s": float(impact_time),
            "lift_time_s": None if lift_time is None else float(lift_time),
            "force_peak_n": float(force_peak),
        },
    )


@dataclass(frozen=True)
class ForceHandle:
    """A force handle's log: axial force (N) on its own clock (``t_ref = clock.ref(time)``)."""

    time: FloatArray  # handle clock, s
    force: FloatArray
    rate: float
    clock: Clock


def force_handle(
    session: PoleSession,
    rate: float = 500.0,
    clock: tuple[float, float] = (1.0 + 120e-6, 2.35),
    taps: bool = True,
    tap_force: float = 400.0,
    noise: float = 1.0,
    seed: int = 7,
) -> ForceHandle:
    """The session's axial force as a separate force handle would log it, in closed form: the half-sine
    F(t) = F₀·sin(π(t − t_plant)/(t_lift − t_plant)) of every skiing contact (``pole_session``'s force),
    sampled at ``rate`` on the handle's clock (``clock`` = (alpha, beta) of t_ref = alpha·t_local + beta),
    and — with ``taps`` — a 10-ms half-sine spike of ``tap_force`` N at each of the six sync taps."""
    clk = Clock(*clock)
    t_end = float(session.grip.time[-1])
    t_local = np.arange(0.0, float(clk.local(np.array([t_end]))[0]), 1.0 / rate, dtype=np.float64)
    t_ref = clk.ref(t_local)
    f = np.zeros(t_local.size)
    f0 = float(session.info.get("force_peak_n", 180.0))
    for tp, tl in zip(session.plant_times, session.lift_times, strict=True):
        m = (t_ref >= tp) & (t_ref < tl)
        f[m] = f0 * np.sin(np.pi * (t_ref[m] - tp) / (tl - tp))
    if taps:
        for tt in session.tap_times:
            m = (t_ref >= tt) & (t_ref < tt + 0.01)
            f[m] += tap_force * np.sin(np.pi * (t_ref[m] - tt) / 0.01)
    if noise:
        f = f + np.random.default_rng(seed).normal(0.0, noise, f.size)
    return ForceHandle(t_local, f, float(rate), clk)
