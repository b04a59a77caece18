"""The time-normalised gait cycle every curve of the project is sampled on.

A stride's curves (knee, hip, GRF) are resampled from heel strike to the next heel strike onto
:data:`CYCLE_POINTS` points at 0, 1, ..., 100 % of the cycle, both heel strikes included, so a
curve has shape ``(101,)`` and a stack of them ``(n_strides, 101)``. The walker, the targets,
the learner's state representations and the study folder's per-percent tables all use this
one grid.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CYCLE_PCT", "CYCLE_POINTS"]

#: Samples of a time-normalised cycle curve (0, 1, ..., 100 % of the cycle, endpoint included).
CYCLE_POINTS = 101
#: The percent of the cycle at each sample, shape ``(101,)``.
CYCLE_PCT = np.linspace(0.0, 100.0, CYCLE_POINTS)
