"""Dynamic time warping, pre-processing, technique baselines and statistics (thesis ch. 4)."""

from .core import METRICS, STEP_PATTERNS, DTWResult, as_series, dtw, dtw_many

__all__ = ["METRICS", "STEP_PATTERNS", "DTWResult", "as_series", "dtw", "dtw_many"]
