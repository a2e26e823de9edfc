"""The whole pole pipeline (issue 6): sync → orientation → contact events → validation → per-cycle table.

The grip IMU's clock is the reference time base. Tip IMU and button logger are put on it by the three-tap
clock fit (or manual offsets); the tip accelerometer is interpolated at the grip samples where hypothesis 1
needs it. Events inside the tap groups are sync gestures, not poling, and are left out of the events,
cycles and validation.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .button import ButtonEvents, debounce_button
from .contacts import CONTACT_METHODS, Contacts, contact_inputs, detect_contacts
from .cycles import CycleTable, cycle_table, propulsive_force
from .filtering import Calibration, as_vectors, check_rate, index_to_time, row_norm
from .force import force_taps, xcorr_offset
from .orientation import Orientation, estimate_orientation
from .sync import ClockFit, SyncError, button_taps, fit_clock, imu_taps, manual_clock
from .validation import Validation, validate_events

FloatArray = NDArray[np.float64]
Progress = Callable[[float, str], None]


@dataclass(frozen=True)
class PoleAnalysis:
    """Everything ``analyze`` computed; ``to_arrays`` (npz) and ``summary`` (JSON) for storage."""

    time: FloatArray
    rate: float
    orientation: Orientation
    contacts: dict[str, Contacts]
    primary: str
    plant_times: dict[str, FloatArray]  # reference clock, s, sync taps excluded
    lift_times: dict[str, FloatArray]
    cycles: CycleTable
    sync: dict[str, ClockFit]
    grip_taps: FloatArray | None
    button: ButtonEvents | None
    button_plants: FloatArray | None  # reference clock
    button_lifts: FloatArray | None
    validation: Validation | None
    propulsive: FloatArray | None
    window: tuple[float, float]
    params: dict[str, Any] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)  # what could not be done (e.g. an unusable button)
    axial: FloatArray | None = None  # axial pole force on the grip samples (N), when a force was given

    @property
    def contact(self) -> NDArray[np.bool_]:
        """Contact state of the primary method per grip sample."""
        c = np.zeros(self.time.size, dtype=bool)
        for p, q in zip(self.plant_times[self.primary], self.lift_times[self.primary], strict=True):
            if np.isfinite(q):
                c[int(np.searchsorted(self.time, p, "left")) : int(np.searchsorted(self.time, q, "left"))] = (
                    True
                )
        return c

    def cycle_rows(self) -> list[dict[str, Any]]:
        return self.cycles.rows()

    def validation_rows(self) -> list[dict[str, Any]]:
        return self.validation.table() if self.validation is not None else []

    def to_arrays(self) -> dict[str, np.ndarray]:
        prim = self.contacts[self.primary]
        out: dict[str, np.ndarray] = {
            "time": self.time,
            "roll": self.orientation.roll,
            "pitch": self.orientation.pitch,
            "contact": self.contact,
            "acc_measured": row_norm(prim.measured),
            "acc_predicted": row_norm(prim.predicted),
            "gyro_bias": self.orientation.gyro_bias,
        }
        for m in self.contacts:
            out[f"{m}_plant_times"] = self.plant_times[m]
            out[f"{m}_lift_times"] = self.lift_times[m]
        for k, v in self.cycles.to_arrays().items():
            out[f"cycle_{k}"] = v
        if self.propulsive is not None:
            out["propulsive_force"] = self.propulsive
        if self.axial is not None:
            out["axial_force"] = self.axial
        if self.button_plants is not None and self.button_lifts is not None:
            out["button_plant_times"] = self.button_plants
            out["button_lift_times"] = self.button_lifts
        if self.validation is not None:
            out.update({f"validation_{k}": v for k, v in self.validation.to_arrays().items()})
        return out

    def summary(self) -> dict[str, Any]:
        return {
            "rate_hz": self.rate,
            "duration_s": float(self.time[-1] - self.time[0]),
            "primary_method": self.primary,
            "window_s": list(self.window),
            "orientation": self.orientation.summary(),
            "events": {
                m: {
                    "n_plants": int(self.plant_times[m].size),
                    "n_lifts": int(np.isfinite(self.lift_times[m]).sum()),
                    "n_rejected": int(self.contacts[m].rejected_times.size),
                }
                for m in self.contacts
            },
            "cycles": self.cycles.summary(),
            "sync": {k: v.summary() for k, v in self.sync.items()},
            "button": self.button.summary() if self.button is not None else None,
            "validation": self.validation_rows(),
            "params": self.params,
            "warnings": list(self.warnings),
        }


def _clock_for(
    name: str,
    stream_taps: FloatArray | None,
    ref_taps: FloatArray | None,
    manual: Mapping[str, Any] | None,
    sync: bool,
) -> ClockFit:
    if manual and name in manual:
        spec = manual[name]
        if isinstance(spec, (tuple, list)):
            return manual_clock(float(spec[0]), float(spec[1]))
        return manual_clock(float(spec))
    if not sync:
        return manual_clock(0.0)
    if stream_taps is None or ref_taps is None:
        raise SyncError(f"{name}: no taps to synchronise with; pass manual_offsets={{'{name}': seconds}}")
    return fit_clock(stream_taps, ref_taps)


def _force_on_grip(
    t: FloatArray,
    force_t: FloatArray,
    force: FloatArray,
    grip_taps: FloatArray | None,
    plants: FloatArray,
    lifts: FloatArray,
    manual: Mapping[str, Any] | None,
    sync: bool,
) -> tuple[FloatArray, ClockFit, str]:
    """The force handle's axial force at the grip samples (NaN outside its span) and the clock used.

    Taps first (the button's method); without them, or with an implausible fit, the lag that aligns the
    force with the primary method's contact phases (cross-correlation)."""
    note = ""
    f_rate = (force_t.size - 1) / (force_t[-1] - force_t[0])
    clk: ClockFit | None = None
    if (manual and "force" in manual) or not sync:
        clk = _clock_for("force", None, None, manual, sync)
    else:
        try:
            clk = _clock_for("force", force_taps(force_t, force, f_rate), grip_taps, None, True)
            if clk.residual_rms > 0.025 or abs(clk.alpha - 1.0) > 0.01:
                raise SyncError(
                    f"force: the tap clock fit is implausible ({1e3 * clk.residual_rms:.0f} ms RMS)"
                )
        except SyncError as err:
            contact = np.zeros(t.size)
            for p, q in zip(plants, lifts, strict=True):
                if np.isfinite(q):
                    contact[int(np.searchsorted(t, p)) : int(np.searchsorted(t, q))] = 1.0
            try:
                clk = xcorr_offset(t, contact, force_t, force)
                note = f"{err}; force synchronised by cross-correlation with the contact phases instead"
            except SyncError as err2:
                clk = manual_clock(0.0)
                note = f"{err}; {err2}; force used on its own clock (offset 0)"
    return np.interp(t, clk.to_reference(force_t), force, left=np.nan, right=np.nan), clk, note


def analyze(
    grip_acc: ArrayLike,
    grip_gyro: ArrayLike,
    rate: float,
    *,
    pole_length: float,
    grip_offset: ArrayLike | None = None,
    grip_time: ArrayLike | None = None,
    tip_acc: ArrayLike | None = None,
    tip_gyro: ArrayLike | None = None,
    tip_time: ArrayLike | None = None,
    tip_rate: float | None = None,
    tip_offset: ArrayLike | None = None,
    button_time: ArrayLike | None = None,
    button_state: ArrayLike | None = None,
    button_stable: int = 2,
    force: ArrayLike | None = None,
    force_time: ArrayLike | None = None,
    speed: float | ArrayLike | None = None,
    grip_calibration: Calibration | None = None,
    tip_calibration: Calibration | None = None,
    orientation_method: str = "pole",
    orientation_gains: Mapping[str, Any] | None = None,
    methods: Sequence[str] | None = None,
    primary: str = "pendulum",
    sync: bool = True,
    manual_offsets: Mapping[str, Any] | None = None,
    contact_options: Mapping[str, Any] | None = None,
    tolerance: float = 0.1,
    progress: Progress | None = None,
) -> PoleAnalysis:
    """Run the whole pole pipeline on one pole (see the module docstring).

    Grip IMU: ``grip_acc`` (m/s²), ``grip_gyro`` (rad/s), n×3 at ``rate`` Hz, optional own ``grip_time``
    (s); ``pole_length`` tip → grip sensor (m); ``grip_offset`` tip → sensor in sensor axes (default
    ``[0, 0, pole_length]``). Tip IMU: arrays on its own clock ``tip_time`` (default uniform at
    ``tip_rate`` or ``rate``), ``tip_offset`` (default ``[0, 0, 0.1]``), same sensor axes as the grip.
    Button: ``button_time`` (s, logger clock) and 0/1 ``button_state``. ``force``: axial force (N) on the
    grip samples, or with ``force_time`` (s) a force handle's own samples and clock: put on the grip clock
    by its three taps, else by cross-correlation with the contact phases (force.py; ``manual_offsets``
    key ``"force"``). ``speed`` (m/s, a number or one per grip sample) adds the power F_prop·v.
    ``grip_calibration``/``tip_calibration`` (from :func:`calibrate` with a lab calibration,
    thesis §5.3) are applied first; without them the gyro bias is still measured at every rest.
    ``manual_offsets``: ``{"tip" | "button": offset_s or (offset_s, alpha)}`` overrides the
    tap sync (``t_ref = alpha·t_stream + offset``); ``sync=False`` assumes all clocks already agree.
    """
    rate = check_rate(rate)
    acc = as_vectors("grip_acc", grip_acc)
    gyro = as_vectors("grip_gyro", grip_gyro, acc.shape[0])
    if grip_calibration is not None:
        acc, gyro = grip_calibration.apply(acc, gyro)
    n = acc.shape[0]
    t = np.arange(n) / rate if grip_time is None else np.asarray(grip_time, dtype=float).reshape(-1)
    if t.size != n:
        raise ValueError(f"grip_time has {t.size} samples, grip_acc {n}")
    r = (
        np.array([0.0, 0.0, float(pole_length)])
        if grip_offset is None
        else np.asarray(grip_offset, dtype=float)
    )
    have_tip = tip_acc is not None or tip_gyro is not None
    if have_tip and (tip_acc is None or tip_gyro is None):
        raise ValueError("tip IMU needs both tip_acc and tip_gyro")
    have_button = button_time is not None or button_state is not None
    if have_button and (button_time is None or button_state is None):
        raise ValueError("button needs both button_time and button_state")
    if methods is None:
        methods = (
            ("pendulum", "velocity_ratio", "fasel", "myklebust")
            if have_tip
            else ("pendulum", "fasel", "myklebust")
        )
    for m in methods:
        if m not in CONTACT_METHODS:
            raise ValueError(f"unknown contact method {m!r}; choose from {', '.join(CONTACT_METHODS)}")
        if m == "velocity_ratio" and not have_tip:
            raise ValueError("method 'velocity_ratio' needs the tip IMU (tip_acc, tip_gyro)")
    if primary not in methods:
        raise ValueError(f"primary method {primary!r} is not among the methods {list(methods)}")
    # the events when the tip IMU turns out unusable and velocity_ratio was primary
    fallback = next((m for m in methods if m != "velocity_ratio"), "pendulum")
    if force is not None:
        force_arr = np.asarray(force, dtype=float).reshape(-1)
        if force_time is not None:
            force_t = np.asarray(force_time, dtype=float).reshape(-1)
            if force_t.size != force_arr.size or force_t.size < 2 or np.any(np.diff(force_t) <= 0):
                raise ValueError(
                    f"force_time ({force_t.size} samples) must increase and match force ({force_arr.size})"
                )
        elif force_arr.size != n:
            raise ValueError(f"force has {force_arr.size} samples, the grip IMU {n}")
    report = progress or (lambda f, s: None)

    # --- 1. synchronisation -----------------------------------------------------------------------------
    report(0.0, "sync")
    need_taps = sync and (
        (have_tip and not (manual_offsets and "tip" in manual_offsets))
        or (have_button and not (manual_offsets and "button" in manual_offsets))
    )
    warnings: list[str] = []
    tip_needs_taps = sync and have_tip and not (manual_offsets and "tip" in manual_offsets)
    grip_taps: FloatArray | None = None
    if need_taps or sync:
        try:
            grip_taps = imu_taps(t, acc, rate, name="grip")
        except SyncError as err:
            if tip_needs_taps:
                warnings.append(f"{err}; the tip IMU cannot be synchronised")
            elif need_taps:  # only the button needed them: it cannot be synchronised, the rest can run
                warnings.append(f"{err}; the button cannot be synchronised")
            grip_taps = None
    clocks: dict[str, ClockFit] = {}
    if tip_acc is not None and tip_gyro is not None:  # have_tip: both given (checked above)
        ta = as_vectors("tip_acc", tip_acc)
        tg = as_vectors("tip_gyro", tip_gyro, ta.shape[0])
        if tip_calibration is not None:
            ta, tg = tip_calibration.apply(ta, tg)
        trate = check_rate(tip_rate if tip_rate is not None else rate)
        tt = (
            np.arange(ta.shape[0]) / trate
            if tip_time is None
            else np.asarray(tip_time, dtype=float).reshape(-1)
        )
        if tt.size != ta.shape[0]:
            raise ValueError(f"tip_time has {tt.size} samples, tip_acc {ta.shape[0]}")
        # a tip that cannot be put on the grip clock is no reason to lose the angles and the grip's events
        # (issue 23: analyze never raises for a session it can read): hypothesis 1 is left out, with a warning
        try:
            taps = None
            if sync and not (manual_offsets and "tip" in manual_offsets):
                taps = imu_taps(tt, ta, trate, name="tip")
            clocks["tip"] = _clock_for("tip", taps, grip_taps, manual_offsets, sync)
        except SyncError as err:
            warnings.append(
                f"tip IMU not used: {err}; method 'velocity_ratio' left out"
                + (f", events from {fallback!r} instead" if primary == "velocity_ratio" else "")
            )
            methods = [m for m in methods if m != "velocity_ratio"] or [fallback]
            if primary == "velocity_ratio":
                primary = fallback
            have_tip = False
        del tg  # validated (and calibrated); no contact method reads the tip gyro
    button: ButtonEvents | None = None
    if have_button:
        # centred: a sampled edge is seen on average half a period late (button.py)
        button = debounce_button(
            np.asarray(button_time, dtype=float), np.asarray(button_state), button_stable, centre=True
        )
        # an unusable button (no tap groups, too few presses, a failed clock fit) is no reason to lose the
        # angles and events: they are returned without the validation, with a warning (issue 23)
        try:
            taps = None
            if sync and not (manual_offsets and "button" in manual_offsets):
                taps = button_taps(button.press_times, name="button")
            clk = _clock_for("button", taps, grip_taps, manual_offsets, sync)
            # taps matched to the wrong presses (e.g. a log that starts after the taps: its first poling
            # presses pass for them) fit badly: a true tap sync leaves a few ms at a 100-Hz logger
            if not clk.manual and (clk.residual_rms > 0.025 or abs(clk.alpha - 1.0) > 0.01):
                raise SyncError(
                    f"button: the tap clock fit is implausible (residual {1e3 * clk.residual_rms:.0f} ms "
                    f"RMS, drift {clk.drift_ppm:.0f} ppm); pass manual_offsets={{'button': seconds}}"
                )
            clocks["button"] = clk
        except SyncError as err:
            warnings.append(f"button not used for validation: {err}")

    # events between the end of the start taps and the start of the end taps
    if grip_taps is not None:
        window = (float(grip_taps[2] + 0.3), float(grip_taps[3] - 0.3))
    else:
        window = (float(t[0]), float(t[-1]))

    # --- 2. orientation -----------------------------------------------------------------------------------
    report(0.15, "orientation")
    gains = dict(orientation_gains or {})
    orientation = estimate_orientation(
        acc,
        gyro,
        rate,
        method=orientation_method,
        grip_offset=r if orientation_method == "pole" else None,
        **gains,
    )

    # --- 3. contact events ----------------------------------------------------------------------------------
    contacts: dict[str, Contacts] = {}
    plants: dict[str, FloatArray] = {}
    lifts: dict[str, FloatArray] = {}
    opts = dict(contact_options or {})
    # the pendulum prediction and residual are shared by all methods: compute them once. Hypothesis 1 runs
    # first: it alone needs the low-passed gyro, which is then released before the other methods add their
    # criteria (peak memory of an hour at 1 kHz); it interpolates the tip accelerometer at the grip samples
    # on the fly instead of a resampled copy.
    prepared = contact_inputs(
        acc,
        gyro,
        rate,
        np.asarray(r, dtype=float),
        orientation,
        float(opts.get("pendulum_cutoff", 25.0)),
        keep_omega="velocity_ratio" in methods,
    )
    order = sorted(methods, key=lambda m: m != "velocity_ratio")
    found: dict[str, Contacts] = {}
    for i, m in enumerate(order):
        report(0.4 + 0.4 * i / len(methods), f"contacts: {m}")
        vr = m == "velocity_ratio"
        found[m] = detect_contacts(
            acc,
            gyro,
            rate,
            float(pole_length),
            r,
            method=m,
            orientation=orientation,
            tip_acc=ta if vr else None,
            tip_offset=tip_offset,
            tip_time=clocks["tip"].to_reference(tt) if vr else None,
            grip_time=t,
            prepared=prepared,
            **opts,
        )
        if vr:
            prepared.omega = None
    del prepared  # the shared inputs the results do not hold (‖f‖, low-passed pole axis) go now
    for m in methods:
        c = contacts[m] = found[m]
        p_ref = index_to_time(c.plant_times * rate, t)
        lifted = np.isfinite(c.lift_times)
        l_ref = np.where(lifted, index_to_time(np.nan_to_num(c.lift_times) * rate, t), np.nan)
        keep = (p_ref > window[0]) & (p_ref < window[1])
        plants[m], lifts[m] = p_ref[keep], l_ref[keep]

    # --- 4. validation against the button ---------------------------------------------------------------
    validation = None
    b_plants = b_lifts = None
    if button is not None and "button" in clocks:
        clk = clocks["button"]
        bp = clk.to_reference(button.press_times)
        bl = clk.to_reference(button.release_times)
        b_plants = bp[(bp > window[0]) & (bp < window[1])]
        b_lifts = bl[(bl > window[0]) & (bl < window[1])]
        validation = validate_events(
            {m: (plants[m], lifts[m]) for m in methods}, b_plants, b_lifts, "button", tolerance
        )

    # --- 5. per-cycle table and force ----------------------------------------------------------------
    report(0.9, "cycles")
    prop = axial = None
    if force is not None:
        if force_time is None:
            axial = force_arr
        else:
            axial, clocks["force"], note = _force_on_grip(
                t, force_t, force_arr, grip_taps, plants[primary], lifts[primary], manual_offsets, sync
            )
            if note:
                warnings.append(note)
        prop = propulsive_force(axial, orientation.roll, orientation.pitch)
    cycles = cycle_table(
        t, plants[primary], lifts[primary], orientation.roll, orientation.pitch, prop, axial, speed
    )
    report(1.0, "done")
    return PoleAnalysis(
        time=t,
        rate=rate,
        orientation=orientation,
        contacts=contacts,
        primary=primary,
        plant_times=plants,
        lift_times=lifts,
        cycles=cycles,
        sync=clocks,
        grip_taps=grip_taps,
        button=button,
        button_plants=b_plants,
        button_lifts=b_lifts,
        validation=validation,
        propulsive=prop,
        window=window,
        params={
            "pole_length_m": float(pole_length),
            "grip_offset_m": r.tolist(),
            "orientation_method": orientation_method,
            "orientation_gains": {k: v for k, v in gains.items() if isinstance(v, (int, float, str, bool))},
            "methods": list(methods),
            "button_stable": button_stable,
            "tolerance_s": tolerance,
            "manual_offsets": {
                k: v if isinstance(v, (int, float)) else list(v) for k, v in (manual_offsets or {}).items()
            },
            "sync": sync,
            "speed_mps": float(np.asarray(speed)) if speed is not None and np.ndim(speed) == 0 else None,
        },
        warnings=warnings,
        axial=axial,
    )
