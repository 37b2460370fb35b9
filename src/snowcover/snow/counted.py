"""What validate counts: each pixel weighed by the share of the snow its slope lets lie,
and the weighted means its figures are (truth.py, products.py). No GL, no rays.
"""

from __future__ import annotations

import numpy as np

#: What the figures count and how, as the report and the JSON say it.
COUNTED_BY = "weighted by f_inc, the share the slope lets lie (walls count nothing)"


def hold_weight(frame) -> np.ndarray:
    """(H, W) float64 in [0, 1]: how much of the snow each pixel's surface lets lie, by its
    slope alone: the frame's inclination term f_inc (its snow normal against up, faded to 0
    at ``slide_limit_deg`` where the snow slides; 0 facing down and on background), from a
    frame drawn without inclination noise."""
    return np.where(frame.mask, np.clip(np.nan_to_num(frame.inclination), 0.0, 1.0), 0.0)


def mean(values: np.ndarray, weights: np.ndarray | None, default: float = 0.0) -> float:
    """The ``weights``-weighted mean of ``values`` (k,) (None: plain), ``default`` when
    nothing weighs."""
    values = np.asarray(values, np.float64)
    if weights is None:
        return float(values.mean()) if len(values) else default
    total = float(np.sum(weights))
    return float(np.dot(values, weights) / total) if total > 0 else default
