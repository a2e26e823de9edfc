"""Dynamic time warping (thesis §4.1): distance, exact path, batches; see :mod:`.core`.

Pure numerics (numpy/numba): arrays in, frozen dataclasses of arrays out.  The technique domain built on
it (baselines, registration, statistics) is :mod:`xcski.engines.technique`.
"""

from .core import METRICS, STEP_PATTERNS, DTWResult, as_series, dtw, dtw_many

__all__ = ["METRICS", "STEP_PATTERNS", "DTWResult", "as_series", "dtw", "dtw_many"]
