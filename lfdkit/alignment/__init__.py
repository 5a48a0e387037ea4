"""Temporal alignment of demonstrations (thesis 6.2.2): dynamic time warping and the TCI.

* :mod:`lfdkit.alignment.dtw` — the DTW recursion (6.58-6.60), the optimal warping path
  (Algorithm 5), the Euclidean local distance (6.61) and the task completion index (6.63, 6.65);
* :mod:`lfdkit.alignment.align` — :class:`DTWAligner`, which warps a set of demonstrations onto
  a reference and resamples them onto a common phase; :meth:`DTWAligner.fit` returns a
  :class:`DTWAlignment` that also places a new demonstration on that phase causally.

Numerics only: numpy and the compiled ``dtaidistance`` kernels, nothing from the plumbing.
"""

from lfdkit.alignment.align import DTWAligner, DTWAlignment
from lfdkit.alignment.dtw import (
    DTWResult,
    cumulative_cost,
    dtw,
    dtw_distance,
    task_completion_index,
    warping_path,
)

__all__ = ["DTWAligner", "DTWAlignment", "DTWResult", "cumulative_cost", "dtw", "dtw_distance", "task_completion_index", "warping_path"]
