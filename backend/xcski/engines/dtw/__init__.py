"""Dynamic time warping, pre-processing, technique baselines and statistics (thesis ch. 4).

Pure numerics (numpy/scipy/numba): arrays in, frozen dataclasses of arrays out.
"""

from .baseline import (
    FEATURES,
    Baseline,
    Comparison,
    Evolution,
    build_baseline,
    compare_to_baseline,
    cycle_features,
    dba,
    evolution,
    held_out_distances,
    pool_comparisons,
)
from .core import METRICS, STEP_PATTERNS, DTWResult, as_series, dtw, dtw_many
from .preprocess import (
    CycleOutliers,
    OffsetCorrection,
    cycle_outliers,
    events_from_times,
    find_cycle_events,
    lowpass,
    map_axes,
    offset_correction,
    resample,
    split_cycles,
    standing_value,
    trim_standstill,
)
from .registration import (
    REGISTRATIONS,
    AmplitudeTiming,
    Registration,
    amplitude_timing,
    register,
    registration_baseline,
    time_normalise,
)
from .stats import (
    Anova,
    BlandAltman,
    MeanSD,
    RepeatedMeasuresAnova,
    SessionTest,
    SystemComparison,
    VarianceComponents,
    anova_table,
    bland_altman,
    compare_systems,
    group_mean_sd,
    mean_sd,
    one_way_anova,
    repeated_measures_anova,
    session_test,
    thesis_anova,
    variance_components,
)

__all__ = [
    "FEATURES", "METRICS", "REGISTRATIONS", "STEP_PATTERNS",
    "AmplitudeTiming", "CycleOutliers", "Registration", "amplitude_timing", "cycle_outliers", "register",
    "registration_baseline", "time_normalise",
    "Anova", "Baseline", "BlandAltman", "Comparison", "DTWResult", "Evolution", "MeanSD", "OffsetCorrection",
    "RepeatedMeasuresAnova", "SessionTest", "SystemComparison", "VarianceComponents",
    "anova_table", "as_series", "bland_altman", "build_baseline", "compare_systems", "compare_to_baseline",
    "cycle_features", "dba", "dtw", "dtw_many", "events_from_times", "evolution", "find_cycle_events",
    "group_mean_sd", "held_out_distances", "lowpass", "map_axes", "mean_sd", "offset_correction",
    "one_way_anova", "pool_comparisons", "resample",
    "repeated_measures_anova", "session_test", "split_cycles", "standing_value", "thesis_anova",
    "trim_standstill", "variance_components",
]
