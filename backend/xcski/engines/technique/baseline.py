"""Technique baselines and their evolution (thesis ch. 4: "DTW ... proposed to create baselines to evaluate
the evolution of the athlete's technique").

Template choice — DTW barycenter averaging (DBA; Petitjean, Ketterlin & Gançarski 2011, *Pattern
Recognition* 44:678).  A plain sample-wise mean of cycles with different timing smears the peaks (the
knee's swing peak moves by several % of the cycle between strides) and shrinks the range of motion; DBA
aligns every member to the current template with the *same* DTW that will later compare trials, replaces
each template sample by the barycentre of the member samples aligned to it, and repeats.  The barycentre
is the one that minimises the local cost used by the alignment, so the total DTW cost of the members can
only decrease from iteration to iteration (fixed paths: the update minimises it; then re-aligning can only
lower it further):

* ``sqeuclidean``: weighted mean (Petitjean's original update);
* ``manhattan`` (default, thesis §4.6) and ``euclidean`` (the same cost in 1-D): weighted median (the
  L1 minimiser; the lower weighted median is taken when two values tie).

For symmetric2 a cell reached by a diagonal step counts twice (its weight in the recurrence).  The start
template is the medoid (member with the smallest summed DTW distance to the others), so the template has
a real cycle's length and shape; iterations stop when the cost no longer decreases by more than ``tol``.

Envelope — every member is aligned to the final template and, per template sample, the member samples
mapped to it are averaged (a warped member on the template's time axis); mean ± SD (ddof = 1) across
members is the baseline's spread.  Features per cycle: peak value (maximum or minimum, see ``peak``) and
its relative timing (fraction of the cycle), range of motion, cycle time.

Held-out member distances — a member's distance to a template that was built *with* it is smaller than a
new cycle's distance (the template was pulled towards it: on real strides 51.6 in-sample against 58.9 for
unchanged held-out strides).  The spread a new trial is judged against therefore uses leave-one-out
distances: each member against the DBA template of the other members (for more than 30 members, 10
interleaved folds: cross-fitting).  ``member_distances`` keeps the in-sample values of the envelope.

Session-level scores — a trial's mean over m cycles is judged by the spread of *means*, not of single
cycles: ``feature_z`` and ``distance_z`` are the t statistics of :func:`~.stats.session_test` (with G ≥ 2
reference sessions: δ / √(σ̂_b² + σ̂_w²/m + s²(x̄_g)/G); with one: Welch's δ / √(s_x²/n + s_y²/m)), the same
formula for every feature and for the distance; ``feature_effect`` / ``distance_effect`` are the effect
sizes δ / SD of a single reference cycle (Glass's Δ), and ``tests`` holds the p-values and the verdict.
"""

from __future__ import annotations

import datetime as _dt
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..dtw import DTWResult, dtw_many
from .registration import Registration, amplitude_timing, registration_baseline, registration_method
from .registration import pool as pool_amplitude_timing
from .stats import SessionTest, session_test

__all__ = [
    "FEATURES",
    "Baseline",
    "Comparison",
    "Evolution",
    "build_baseline",
    "compare_to_baseline",
    "cycle_features",
    "dba",
    "evolution",
    "held_out_distances",
    "pool_comparisons",
]

FloatArray = NDArray[np.float64]
Progress = Callable[[float, str], None]
FEATURES: tuple[str, ...] = ("peak", "peak_timing", "range_of_motion", "cycle_time")


def _cycle(name: str, c: ArrayLike) -> FloatArray:
    a = np.asarray(c, dtype=np.float64)
    if a.ndim == 2 and a.shape[1] == 1:
        a = a[:, 0]
    if a.ndim != 1:
        raise ValueError(f"{name}: a baseline is built from one signal; expected a 1-D cycle, "
                         f"got shape {a.shape}")
    if a.size < 2:
        raise ValueError(f"{name}: a cycle needs at least 2 samples, got {a.size}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: non-finite value at sample {int(np.argmax(~np.isfinite(a)))}")
    return a


def _window(n: int, m: int, fraction: float | None) -> int | None:
    # A band relative to the longer cycle, widened to |N - M| so that a closed alignment exists.
    if fraction is None:
        return None
    return max(abs(n - m), int(math.ceil(fraction * max(n, m))))


def _peak(peak: str) -> Literal["max", "min"]:
    """A stored baseline's peak side (a plain string in its JSON), checked."""
    if peak not in ("max", "min"):
        raise ValueError(f"peak must be 'max' or 'min', not {peak!r}")
    return cast(Literal["max", "min"], peak)


def cycle_features(cycles: Sequence[ArrayLike], fs: float, peak: Literal["max", "min"] = "max"
                   ) -> dict[str, FloatArray]:
    """Key features per cycle.

    ``peak`` — maximum (``"max"``, e.g. Plug-in Gait knee flexion, positive in flexion) or minimum
    (``"min"``, e.g. the included knee angle of §4.3, 180° when extended) value; ``peak_timing`` — its
    position as a fraction of the cycle (sample index / length, cycles being half-open ``[start, next)``);
    ``range_of_motion`` — max − min; ``cycle_time`` — length / fs (s).
    """
    if peak not in ("max", "min"):
        raise ValueError(f"peak must be 'max' or 'min', got {peak!r}")
    if not (np.isfinite(fs) and fs > 0):
        raise ValueError(f"fs must be a positive finite number, got {fs!r}")
    cs = [_cycle(f"cycles[{k}]", c) for k, c in enumerate(cycles)]
    idx = np.array([int(np.argmax(c) if peak == "max" else np.argmin(c)) for c in cs], dtype=np.int64)
    return {
        "peak": np.array([c[i] for c, i in zip(cs, idx, strict=True)], dtype=np.float64),
        "peak_timing": np.array([i / c.size for c, i in zip(cs, idx, strict=True)], dtype=np.float64),
        "range_of_motion": np.array([np.ptp(c) for c in cs], dtype=np.float64),
        "cycle_time": np.array([c.size / fs for c in cs], dtype=np.float64),
    }


def _path(r: DTWResult) -> NDArray[np.int64]:
    """The warping path of an alignment made with ``return_path=True`` (every alignment here is)."""
    if r.path is None:
        raise ValueError("internal: an alignment without its path")
    return r.path


def _step_weights(path: NDArray[np.int64], step_pattern: str) -> FloatArray:
    w = np.ones(len(path))
    if step_pattern == "symmetric2" and len(path) > 1:
        d = np.diff(path, axis=0)
        w[1:][(d[:, 0] == 1) & (d[:, 1] == 1)] = 2.0
    return w


def _aligned_on_template(path: NDArray[np.int64], values: FloatArray, length: int) -> FloatArray:
    """Member on the template's axis: mean of the member samples aligned to each template sample."""
    s = np.bincount(path[:, 0], weights=values[path[:, 1]], minlength=length)
    c = np.bincount(path[:, 0], minlength=length)
    return s / c


def _weighted_median_by_group(groups: NDArray[np.int64], values: FloatArray, weights: FloatArray,
                              n_groups: int) -> FloatArray:
    order = np.lexsort((values, groups))
    g, v, w = groups[order], values[order], weights[order]
    cw = np.cumsum(w)
    totals = np.bincount(g, weights=w, minlength=n_groups)
    before = np.concatenate(([0.0], np.cumsum(totals)[:-1]))
    # First element of each group whose cumulative weight reaches half of the group's weight.
    target = before + 0.5 * totals
    pos = np.searchsorted(cw, target - 1e-12 * np.maximum(1.0, np.abs(target)), side="left")
    return v[np.minimum(pos, len(v) - 1)]


def _dba_update(template_len: int, results: Sequence[DTWResult], members: Sequence[FloatArray],
                metric: str, step_pattern: str) -> FloatArray:
    gi = np.concatenate([r.index1 for r in results])
    vals = np.concatenate([m[r.index2] for r, m in zip(results, members, strict=True)])
    wts = np.concatenate([_step_weights(_path(r), step_pattern) for r in results])
    if metric == "sqeuclidean":
        return np.bincount(gi, weights=wts * vals, minlength=template_len) / np.bincount(
            gi, weights=wts, minlength=template_len)
    return _weighted_median_by_group(gi, vals, wts, template_len)


def _align_all(template: FloatArray, members: Sequence[FloatArray], metric: str, step_pattern: str,
               window_fraction: float | None) -> list[DTWResult]:
    windows = [_window(template.size, m.size, window_fraction) for m in members]
    return dtw_many(template, members, metric=metric, step_pattern=step_pattern, window=windows)


def _pairwise(members: Sequence[FloatArray], metric: str, step_pattern: str,
              window_fraction: float | None) -> FloatArray:
    k = len(members)
    dmat = np.zeros((k, k))
    for a in range(k - 1):
        # Each member against the ones after it as one batch (dtw_many: a compiled loop over them).
        rest = members[a + 1:]
        windows = [_window(members[a].size, b.size, window_fraction) for b in rest]
        dmat[a, a + 1:] = [r.distance for r in dtw_many(members[a], rest, metric=metric,
                                                        step_pattern=step_pattern, window=windows,
                                                        return_path=False)]
    return dmat + dmat.T


def held_out_distances(
    members: Sequence[FloatArray],
    *,
    metric: str = "manhattan",
    step_pattern: str = "symmetric1",
    window_fraction: float | None = None,
    max_iter: int = 20,
    max_folds: int = 30,
    progress: Progress | None = None,
) -> FloatArray:
    """Each member's DTW distance to the DBA template of the *other* members (leave-one-out; with more than
    ``max_folds`` members, 10 interleaved folds).  These are distributed like the distances of new,
    unchanged cycles, unlike in-sample distances (see the module docstring)."""
    ms = [_cycle(f"members[{k}]", c) for k, c in enumerate(members)]
    n = len(ms)
    if n < 2:
        raise ValueError(f"held_out_distances: need at least 2 members, got {n}")
    folds = n if n <= max_folds else 10
    fold = np.arange(n) % folds  # interleaved: members come in recording order
    dmat = _pairwise(ms, metric, step_pattern, window_fraction)
    out = np.empty(n)
    for f in range(folds):
        test = np.nonzero(fold == f)[0]
        train = np.nonzero(fold != f)[0]
        sub = dmat[np.ix_(train, train)]
        init = ms[int(train[np.argmin(sub.sum(axis=1))])]
        tpl, _ = dba([ms[i] for i in train], metric=metric, step_pattern=step_pattern,
                     window_fraction=window_fraction, max_iter=max_iter, init=init)
        held = [ms[i] for i in test]
        windows = [_window(tpl.size, c.size, window_fraction) for c in held]
        out[test] = [r.distance for r in dtw_many(tpl, held, metric=metric, step_pattern=step_pattern,
                                                  window=windows, return_path=False)]
        if progress is not None:
            progress((f + 1) / folds, "held-out distances")
    return out


def dba(
    cycles: Sequence[ArrayLike],
    *,
    metric: str = "manhattan",
    step_pattern: str = "symmetric1",
    window_fraction: float | None = None,
    max_iter: int = 20,
    tol: float = 1e-9,
    init: ArrayLike | None = None,
    progress: Progress | None = None,
) -> tuple[FloatArray, FloatArray]:
    """DTW barycenter averaging (see the module docstring).  Returns ``(template, cost_history)`` where
    ``cost_history[k]`` is the summed DTW distance of the members to the template after ``k`` updates
    (non-increasing)."""
    members = [_cycle(f"cycles[{k}]", c) for k, c in enumerate(cycles)]
    if not members:
        raise ValueError("dba: no cycles given")
    if init is None:
        dmat = _pairwise(members, metric, step_pattern, window_fraction)
        template = members[int(np.argmin(dmat.sum(axis=1)))].copy()
    else:
        template = _cycle("init", init).copy()
    results = _align_all(template, members, metric, step_pattern, window_fraction)
    history = [float(sum(r.distance for r in results))]
    for it in range(max_iter):
        candidate = _dba_update(template.size, results, members, metric, step_pattern)
        cand_results = _align_all(candidate, members, metric, step_pattern, window_fraction)
        cost = float(sum(r.distance for r in cand_results))
        if progress is not None:
            progress((it + 1) / max_iter, "dba")
        if cost > history[-1] - tol * max(1.0, abs(history[-1])):
            if cost <= history[-1]:
                template, results = candidate, cand_results
                history.append(cost)
            break
        template, results = candidate, cand_results
        history.append(cost)
    return template, np.asarray(history)


def _jsonable(v: Any) -> Any:
    if isinstance(v, np.ndarray):
        return [_jsonable(x) for x in v.tolist()] if v.dtype.kind == "f" else v.tolist()
    if isinstance(v, float | np.floating):
        f = float(v)
        return f if math.isfinite(f) else None
    if isinstance(v, list):
        return [_jsonable(x) for x in v]
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, np.integer):
        return int(v)
    return v


def _floats(v: Any) -> FloatArray:
    return np.array([np.nan if x is None else x for x in v] if np.ndim(v) == 1 else
                    [[np.nan if y is None else y for y in row] for row in v], dtype=np.float64)


@dataclass(frozen=True)
class Baseline:
    """An athlete's reference for one signal: DBA template, envelope and member features."""

    template: FloatArray
    envelope_mean: FloatArray
    envelope_sd: FloatArray
    members_aligned: FloatArray  # members × template length
    member_distances: FloatArray
    member_features: dict[str, FloatArray]
    fs: float
    metric: str
    step_pattern: str
    window_fraction: float | None
    peak: str
    dba_cost: FloatArray
    member_ids: list[str] = field(default_factory=list)
    signal: str = ""
    unit: str = ""
    # Leave-one-out distances (empty for a baseline stored before they existed: then the in-sample ones
    # are used and ``distance_reference`` says so).
    held_out_distances: FloatArray = field(default_factory=lambda: np.zeros(0))
    # The session (e.g. training-session id or date) each member cycle comes from; empty: one session.
    member_sessions: list[str] = field(default_factory=list)
    # Amplitude/timing registration of the members (see .registration); None for an old baseline.
    registration: Registration | None = None

    @property
    def n_members(self) -> int:
        return int(self.members_aligned.shape[0])

    @property
    def distance_reference(self) -> str:
        return "held-out (leave-one-out)" if self.held_out_distances.size == self.n_members else "in-sample"

    @property
    def reference_distances(self) -> FloatArray:
        """The member distances new cycles are judged against (held-out when available)."""
        return self.held_out_distances if self.held_out_distances.size == self.n_members \
            else self.member_distances

    def sessions_of(self, values: FloatArray) -> list[FloatArray]:
        """Member values split by member session, in order of first appearance."""
        if len(self.member_sessions) != values.size:
            return [values]
        keys = list(dict.fromkeys(self.member_sessions))
        labels = np.array([keys.index(k) for k in self.member_sessions])
        return [values[labels == g] for g in range(len(keys))]

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable (NaN → null); inverse of :meth:`from_dict`."""
        return _jsonable({
            "kind": "xcski.dtw.Baseline", "version": 2,
            "template": self.template, "envelope_mean": self.envelope_mean, "envelope_sd": self.envelope_sd,
            "members_aligned": self.members_aligned, "member_distances": self.member_distances,
            "member_features": {k: v for k, v in self.member_features.items()},
            "fs": self.fs, "metric": self.metric, "step_pattern": self.step_pattern,
            "window_fraction": self.window_fraction, "peak": self.peak, "dba_cost": self.dba_cost,
            "member_ids": list(self.member_ids), "signal": self.signal, "unit": self.unit,
            "held_out_distances": self.held_out_distances, "member_sessions": list(self.member_sessions),
            "registration": None if self.registration is None else self.registration.to_dict(),
        })

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Baseline:
        if d.get("kind") != "xcski.dtw.Baseline":
            raise ValueError(f"not a serialised Baseline (kind={d.get('kind')!r})")
        try:
            return cls(
                template=_floats(d["template"]), envelope_mean=_floats(d["envelope_mean"]),
                envelope_sd=_floats(d["envelope_sd"]), members_aligned=_floats(d["members_aligned"]),
                member_distances=_floats(d["member_distances"]),
                member_features={k: _floats(v) for k, v in d["member_features"].items()},
                fs=float(d["fs"]), metric=str(d["metric"]), step_pattern=str(d["step_pattern"]),
                window_fraction=None if d["window_fraction"] is None else float(d["window_fraction"]),
                peak=str(d["peak"]), dba_cost=_floats(d["dba_cost"]),
                member_ids=[str(x) for x in d.get("member_ids", [])], signal=str(d.get("signal", "")),
                unit=str(d.get("unit", "")),
                held_out_distances=_floats(d.get("held_out_distances", [])).reshape(-1),
                member_sessions=[str(x) for x in d.get("member_sessions", [])],
                registration=(Registration.from_dict(d["registration"]) if d.get("registration") is not None
                              else None),
            )
        except KeyError as exc:
            raise ValueError(f"serialised Baseline lacks the field {exc.args[0]!r}") from None


def build_baseline(
    cycles: Sequence[ArrayLike],
    fs: float,
    *,
    metric: str = "manhattan",
    step_pattern: str = "symmetric1",
    window_fraction: float | None = None,
    peak: Literal["max", "min"] = "max",
    max_iter: int = 20,
    member_ids: Sequence[str] | None = None,
    member_sessions: Sequence[str] | None = None,
    signal: str = "",
    unit: str = "",
    held_out: bool = True,
    registration: str | None = "landmark",
    progress: Progress | None = None,
) -> Baseline:
    """Baseline from reference cycles (e.g. right-knee flexion of chosen trials, one array per cycle at
    sampling rate ``fs``); see the module docstring for the template, the envelope and the held-out
    distances (``held_out=False`` skips them: comparisons then fall back to the in-sample spread).
    ``member_sessions`` names the session of each cycle, so that later sessions are judged against the
    spread of session means.  ``registration`` — the method that separates amplitude from timing
    (:mod:`.registration`; None: no amplitude/timing report)."""
    members = [_cycle(f"cycles[{k}]", c) for k, c in enumerate(cycles)]
    if len(members) < 2:
        raise ValueError(f"build_baseline: need at least 2 reference cycles, got {len(members)}")
    if member_ids is not None and len(member_ids) != len(members):
        raise ValueError(f"build_baseline: {len(member_ids)} member ids for {len(members)} cycles")
    if member_sessions is not None and len(member_sessions) != len(members):
        raise ValueError(f"build_baseline: {len(member_sessions)} member sessions for {len(members)} cycles")
    if window_fraction is not None and not (0 <= window_fraction <= 1):
        raise ValueError(f"window_fraction must be in [0, 1] or None, got {window_fraction}")
    feats = cycle_features(members, fs, peak)

    share = 0.5 if held_out else 0.9

    def dba_progress(f: float, stage: str) -> None:
        if progress is not None:
            progress(share * f, stage)

    def held_progress(f: float, stage: str) -> None:
        if progress is not None:
            progress(0.5 + 0.45 * f, stage)

    template, history = dba(members, metric=metric, step_pattern=step_pattern,
                            window_fraction=window_fraction, max_iter=max_iter, progress=dba_progress)
    results = _align_all(template, members, metric, step_pattern, window_fraction)
    aligned = np.vstack([_aligned_on_template(_path(r), m, template.size)
                         for r, m in zip(results, members, strict=True)])
    # At most 5 DBA updates per held-out template: on real strides (gaitmap, 12 members) the mean held-out
    # distance moves by < 1 % between 5 and 20 updates, and this keeps the baseline build ~4× cheaper.
    held = (held_out_distances(members, metric=metric, step_pattern=step_pattern,
                               window_fraction=window_fraction, max_iter=min(max_iter, 5),
                               progress=held_progress)
            if held_out else np.zeros(0))
    reg = (registration_baseline(members, method=registration_method(registration), peak=peak)
           if registration is not None else None)
    if progress is not None:
        progress(1.0, "envelope")
    return Baseline(
        template=template, envelope_mean=aligned.mean(axis=0), envelope_sd=aligned.std(axis=0, ddof=1),
        members_aligned=aligned, member_distances=np.array([r.distance for r in results]),
        member_features=feats, fs=float(fs), metric=metric, step_pattern=step_pattern,
        window_fraction=window_fraction, peak=peak, dba_cost=history,
        member_ids=[str(m) for m in member_ids] if member_ids is not None else [],
        signal=signal, unit=unit, held_out_distances=held,
        member_sessions=[str(m) for m in member_sessions] if member_sessions is not None else [],
        registration=reg,
    )


def _z(delta: FloatArray | float, sd: FloatArray | float) -> FloatArray:
    d = np.asarray(delta, dtype=np.float64)
    s = np.broadcast_to(np.asarray(sd, dtype=np.float64), d.shape)
    out = np.full(d.shape, np.nan)
    np.divide(d, s, out=out, where=s > 0)
    return out


@dataclass(frozen=True)
class Comparison:
    """Trial cycle(s) against a baseline; arrays have one row per compared cycle.

    ``aligned`` — each cycle on the template's axis; ``local_deviation`` — aligned − template (where in
    the cycle the trial differs, signal units); ``local_z`` — (aligned − envelope mean) / envelope SD.
    ``feature_delta[f]`` = mean over the trial's cycles − mean of the reference (members; the mean of the
    member sessions' means when there are several); ``feature_effect[f]`` = that delta / the SD of a single
    reference cycle (Glass's Δ); ``feature_z[f]`` = the session-level score delta / SE of
    :func:`~.stats.session_test` (the spread of session means, or the standard error with one reference
    session).  ``distance_*`` are the same for the DTW distance, against the members' held-out distances
    (one-sided: only a larger distance is a change).  ``tests[f]`` holds each test's p-value, method and
    verdict ("changed (p = …)"); ``reference_values[f]`` the reference values per session (for pooling);
    ``amplitude_timing`` the amplitude deviation (signal units) and timing shift (fraction of the cycle) per
    phase with the baseline's spread (:class:`~.registration.AmplitudeTiming`).
    """

    distances: FloatArray
    normalized_distances: FloatArray
    aligned: FloatArray
    local_deviation: FloatArray
    local_z: FloatArray
    features: dict[str, FloatArray]
    feature_mean: dict[str, float]
    feature_delta: dict[str, float]
    feature_z: dict[str, float]
    distance_mean: float
    distance_z: float
    paths: list[NDArray[np.int64]]
    feature_effect: dict[str, float] = field(default_factory=dict)
    distance_effect: float = math.nan
    tests: dict[str, dict[str, Any]] = field(default_factory=dict)
    reference_values: dict[str, list[FloatArray]] = field(default_factory=dict)
    distance_reference: str = ""
    # Amplitude and timing per phase (AmplitudeTiming.to_dict(); empty without a registration).
    amplitude_timing: dict[str, Any] = field(default_factory=dict)

    @property
    def n_cycles(self) -> int:
        return int(self.distances.size)

    def to_dict(self, include_paths: bool = False) -> dict[str, Any]:
        """JSON-serialisable (NaN → null).  Paths are long (k×2 per cycle) and optional."""
        d: dict[str, Any] = {
            "kind": "xcski.dtw.Comparison", "version": 2,
            "distances": self.distances, "normalized_distances": self.normalized_distances,
            "aligned": self.aligned, "local_deviation": self.local_deviation, "local_z": self.local_z,
            "features": dict(self.features), "feature_mean": dict(self.feature_mean),
            "feature_delta": dict(self.feature_delta), "feature_z": dict(self.feature_z),
            "distance_mean": self.distance_mean, "distance_z": self.distance_z,
            "feature_effect": dict(self.feature_effect), "distance_effect": self.distance_effect,
            "tests": {k: dict(v) for k, v in self.tests.items()},
            "reference_values": {k: list(v) for k, v in self.reference_values.items()},
            "distance_reference": self.distance_reference,
            "amplitude_timing": dict(self.amplitude_timing),
        }
        if include_paths:
            d["paths"] = [p.tolist() for p in self.paths]
        return _jsonable(d)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Comparison:
        if d.get("kind") != "xcski.dtw.Comparison":
            raise ValueError(f"not a serialised Comparison (kind={d.get('kind')!r})")

        def f(v: Any) -> float:
            return math.nan if v is None else float(v)

        try:
            return cls(
                distances=_floats(d["distances"]), normalized_distances=_floats(d["normalized_distances"]),
                aligned=_floats(d["aligned"]), local_deviation=_floats(d["local_deviation"]),
                local_z=_floats(d["local_z"]), features={k: _floats(v) for k, v in d["features"].items()},
                feature_mean={k: f(v) for k, v in d["feature_mean"].items()},
                feature_delta={k: f(v) for k, v in d["feature_delta"].items()},
                feature_z={k: f(v) for k, v in d["feature_z"].items()},
                distance_mean=f(d["distance_mean"]), distance_z=f(d["distance_z"]),
                paths=[np.asarray(p, dtype=np.int64).reshape(-1, 2) for p in d.get("paths", [])],
                feature_effect={k: f(v) for k, v in d.get("feature_effect", {}).items()},
                distance_effect=f(d.get("distance_effect")),
                tests={k: dict(v) for k, v in d.get("tests", {}).items()},
                reference_values={k: [_floats(g).reshape(-1) for g in v]
                                  for k, v in d.get("reference_values", {}).items()},
                distance_reference=str(d.get("distance_reference", "")),
                amplitude_timing=dict(d.get("amplitude_timing") or {}),
            )
        except KeyError as exc:
            raise ValueError(f"serialised Comparison lacks the field {exc.args[0]!r}") from None


def _scores(features: Mapping[str, FloatArray], distances: FloatArray,
            reference: Mapping[str, list[FloatArray]]) -> dict[str, SessionTest]:
    """One :func:`~.stats.session_test` per feature and for the distance (one-sided: larger = changed)."""
    out = {k: session_test(reference[k], v) for k, v in features.items()}
    out["distance"] = session_test(reference["distance"], distances, alternative="greater")
    return out


def _comparison_fields(features: dict[str, FloatArray], distances: FloatArray,
                       reference: dict[str, list[FloatArray]]) -> dict[str, Any]:
    tests = _scores(features, distances, reference)
    return {
        "features": features,
        "feature_mean": {k: float(v.mean()) for k, v in features.items()},
        "feature_delta": {k: tests[k].delta for k in features},
        "feature_z": {k: tests[k].statistic for k in features},
        "feature_effect": {k: tests[k].effect_size for k in features},
        "distance_mean": float(distances.mean()),
        "distance_z": tests["distance"].statistic,
        "distance_effect": tests["distance"].effect_size,
        "tests": {k: t.to_dict() for k, t in tests.items()},
        "reference_values": reference,
    }


def compare_to_baseline(
    cycles: ArrayLike | Sequence[ArrayLike],
    baseline: Baseline,
    *,
    progress: Progress | None = None,
) -> Comparison:
    """Compare one cycle (1-D array) or several (a sequence of 1-D arrays, e.g. one session) with
    ``baseline``, using the baseline's own metric, step pattern and window so distances are comparable
    with its members'.  Scores and tests: see :class:`Comparison` and the module docstring."""
    single = (isinstance(cycles, np.ndarray) and cycles.ndim == 1) or (
        isinstance(cycles, Sequence) and len(cycles) > 0 and np.ndim(cycles[0]) == 0)
    cs = ([_cycle("cycle", cast(ArrayLike, cycles))] if single
          else [_cycle(f"cycles[{k}]", c) for k, c in enumerate(cast(Sequence[ArrayLike], cycles))])
    if not cs:
        raise ValueError("compare_to_baseline: no cycles given")
    tpl = baseline.template
    windows = [_window(tpl.size, c.size, baseline.window_fraction) for c in cs]
    res = dtw_many(tpl, cs, metric=baseline.metric, step_pattern=baseline.step_pattern, window=windows,
                   progress=progress)
    aligned = np.vstack([_aligned_on_template(_path(r), c, tpl.size)
                         for r, c in zip(res, cs, strict=True)])
    feats = cycle_features(cs, baseline.fs, _peak(baseline.peak))
    dist = np.array([r.distance for r in res])
    reference = {k: baseline.sessions_of(np.asarray(v, dtype=np.float64))
                 for k, v in baseline.member_features.items()}
    reference["distance"] = baseline.sessions_of(baseline.reference_distances)
    at = ({} if baseline.registration is None else
          amplitude_timing(cs, baseline.registration, peak=baseline.peak).to_dict())
    return Comparison(
        distances=dist, normalized_distances=np.array([r.normalized_distance for r in res]),
        aligned=aligned, local_deviation=aligned - tpl,
        local_z=_z(aligned - baseline.envelope_mean, baseline.envelope_sd),
        paths=[_path(r) for r in res],
        distance_reference=baseline.distance_reference, amplitude_timing=at,
        **_comparison_fields(feats, dist, reference),
    )


def pool_comparisons(comparisons: Sequence[Comparison]) -> Comparison:
    """One comparison from several against the same baseline (e.g. all recordings of one session): cycles
    are pooled and the session-level scores and tests recomputed on the pooled cycles (comparisons stored
    before the tests existed: deltas and z-scores averaged with the cycle counts as weights)."""
    if not comparisons:
        raise ValueError("pool_comparisons: no comparisons given")
    if len(comparisons) == 1:
        return comparisons[0]
    cs = list(comparisons)
    feats = {k: np.concatenate([c.features[k] for c in cs]) for k in cs[0].features}
    dist = np.concatenate([c.distances for c in cs])
    arrays: dict[str, Any] = {
        "distances": dist, "normalized_distances": np.concatenate([c.normalized_distances for c in cs]),
        "aligned": np.vstack([c.aligned for c in cs]),
        "local_deviation": np.vstack([c.local_deviation for c in cs]),
        "local_z": np.vstack([c.local_z for c in cs]), "paths": [p for c in cs for p in c.paths],
        "distance_reference": cs[0].distance_reference,
        "amplitude_timing": pool_amplitude_timing([c.amplitude_timing for c in cs]),
    }
    reference = cs[0].reference_values
    if reference and set(reference) >= set(feats) | {"distance"}:
        return Comparison(**arrays, **_comparison_fields(feats, dist, reference))
    weights = np.array([c.n_cycles for c in cs], dtype=np.float64)

    def wmean(values: Sequence[float]) -> float:
        return float(np.average(np.asarray(values, dtype=np.float64), weights=weights))

    return Comparison(
        **arrays, features=feats,
        feature_mean={k: float(v.mean()) for k, v in feats.items()},
        feature_delta={k: wmean([c.feature_delta[k] for c in cs]) for k in feats},
        feature_z={k: wmean([c.feature_z[k] for c in cs]) for k in feats},
        distance_mean=float(dist.mean()), distance_z=wmean([c.distance_z for c in cs]),
    )


@dataclass(frozen=True)
class Evolution:
    """Per-session series for one athlete and signal, sorted by date."""

    dates: list[str]
    n_cycles: NDArray[np.int64]
    distance_mean: FloatArray
    distance_sd: FloatArray
    distance_z: FloatArray
    feature_mean: dict[str, FloatArray]
    feature_sd: dict[str, FloatArray]
    feature_delta: dict[str, FloatArray]
    feature_z: dict[str, FloatArray]

    def to_dict(self) -> dict[str, Any]:
        return _jsonable({
            "kind": "xcski.dtw.Evolution", "dates": list(self.dates), "n_cycles": self.n_cycles,
            "distance_mean": self.distance_mean, "distance_sd": self.distance_sd,
            "distance_z": self.distance_z, "feature_mean": dict(self.feature_mean),
            "feature_sd": dict(self.feature_sd),
            "feature_delta": dict(self.feature_delta), "feature_z": dict(self.feature_z),
        })

    def to_rows(self) -> list[dict[str, Any]]:
        """One flat row per session (for CSV export)."""
        rows = []
        for s, date in enumerate(self.dates):
            row: dict[str, Any] = {"date": date, "n_cycles": int(self.n_cycles[s]),
                                   "distance_mean": self.distance_mean[s], "distance_sd": self.distance_sd[s],
                                   "distance_z": self.distance_z[s]}
            for k in self.feature_mean:
                row[f"{k}_mean"] = self.feature_mean[k][s]
                row[f"{k}_sd"] = self.feature_sd[k][s]
                row[f"{k}_delta"] = self.feature_delta[k][s]
                row[f"{k}_z"] = self.feature_z[k][s]
            rows.append(_jsonable(row))
        return rows


def evolution(sessions: Sequence[tuple[_dt.date | str, Comparison]]) -> Evolution:
    """Turn ``[(session date, comparison against the same baseline), ...]`` into per-session series."""
    if not sessions:
        raise ValueError("evolution: no sessions given")
    items = []
    for k, (date, comp) in enumerate(sessions):
        if isinstance(date, _dt.date):
            key = date.isoformat()
        else:
            try:
                key = _dt.date.fromisoformat(str(date)[:10]).isoformat() + str(date)[10:]
            except ValueError:
                raise ValueError(f"evolution: sessions[{k}] date {date!r} is not an ISO date") from None
        items.append((key, comp))
    items.sort(key=lambda t: t[0])
    comps = [c for _, c in items]
    names = list(comps[0].features)

    def sd(v: FloatArray) -> float:
        return float(v.std(ddof=1)) if v.size > 1 else math.nan

    return Evolution(
        dates=[d for d, _ in items],
        n_cycles=np.array([c.n_cycles for c in comps], dtype=np.int64),
        distance_mean=np.array([c.distance_mean for c in comps]),
        distance_sd=np.array([sd(c.distances) for c in comps]),
        distance_z=np.array([c.distance_z for c in comps]),
        feature_mean={k: np.array([c.feature_mean[k] for c in comps]) for k in names},
        feature_sd={k: np.array([sd(c.features[k]) for c in comps]) for k in names},
        feature_delta={k: np.array([c.feature_delta[k] for c in comps]) for k in names},
        feature_z={k: np.array([c.feature_z[k] for c in comps]) for k in names},
    )
