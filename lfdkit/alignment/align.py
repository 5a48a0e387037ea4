"""Align a set of demonstrations on a common phase with DTW (thesis 6.2.2).

How it works (:meth:`DTWAligner.align`):

1. Each demonstration becomes a sequence: the chosen channels stacked as ``(T, d)``
   (``distance="euclidean"``, local distance 6.61) or their task completion index ``zeta``
   (``distance="tci"``, 6.63/6.65, a ``(T,)`` sequence compared with ``|zeta_1 - zeta_2|``).
2. A *reference* is chosen: by default the **medoid**, the demonstration whose summed DTW
   distance to all the others is smallest (ties: the first); alternatively the demonstration of
   median duration (``"median_duration"``, the lower median for an even count) or a given index.
3. Every demonstration is warped onto the reference: along its optimal warping path, each
   reference sample ``i`` is matched to the mean time ``tau(i)`` of the samples of the
   demonstration paired with it; where several reference samples share one sample of the
   demonstration (it moved faster there), ``tau`` is interpolated linearly between the centres
   of such runs instead of being held constant. ``tau`` is non-decreasing, and the channels
   (all of them, not only those used for the distance) are linearly interpolated at ``tau``.
4. The common phase is the reference's phase ``s = (t_ref - t0) / (t_end - t0)`` in ``[0, 1]``;
   with ``n_samples`` the warps are resampled onto that many evenly spaced phases instead.

The returned demonstrations share their time stamps: ``t = t0_ref + s * duration_ref``. Hence
their ``"phase"`` column (``Demonstration.phase``, the ``"phase"`` input of a design) *is* the
common phase, identical across demonstrations (which the replication path of the GP exploits).
``"phase"`` is a reserved name of :class:`~lfdkit.data.demonstration.Demonstration`, so it is
carried by ``t`` rather than stored as a channel. Each aligned demonstration also gets a channel
``"source_time"`` (s): the time in the original recording mapped to each phase sample, and attrs
``aligned_to`` (the reference name).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from lfdkit.alignment.dtw import cumulative_cost, dtw_distance, task_completion_index, warping_path
from lfdkit.data.demonstration import Demonstration
from lfdkit.errors import DataError

#: Name of the channel holding the original time of each aligned sample.
SOURCE_TIME = "source_time"


@dataclass(frozen=True)
class AlignmentResult:
    """Everything :meth:`DTWAligner.align_with_info` computes.

    Attributes:
        demos: the aligned demonstrations (same order as the input).
        reference: index of the reference demonstration.
        phase: ``(S,)`` common phase grid in ``[0, 1]``.
        warps: per demonstration, ``(S,)`` original times ``tau`` matched to the phase grid.
        distances: ``(K,)`` DTW distance of each demonstration to the reference.
        paths: per demonstration, its ``(l, 2)`` warping path against the reference
            (column 0: reference index, column 1: demonstration index).
    """

    demos: list[Demonstration]
    reference: int
    phase: np.ndarray
    warps: list[np.ndarray]
    distances: np.ndarray
    paths: list[np.ndarray]


class DTWAligner:
    """Dynamic-time-warping aligner of demonstrations onto a common phase.

    Args:
        distance: ``"euclidean"`` (6.61 on the stacked channels) or ``"tci"`` (6.63-6.65).
        reference: ``"medoid"`` (default), ``"median_duration"`` or an int index into the list.
        window: optional Sakoe-Chiba band, in samples (see :func:`~lfdkit.alignment.dtw.cumulative_cost`).
        n_samples: resample the aligned demonstrations onto this many evenly spaced phases
            (default: keep the reference's samples).
        channels: channels the distance uses; when set they take precedence over those given to
            :meth:`align` (``None``: those given to :meth:`align`, else every channel common to
            all the demonstrations).
    """

    def __init__(self, distance: str = "euclidean", reference: str | int = "medoid",
                 window: int | None = None, n_samples: int | None = None,
                 channels: Sequence[str] | None = None):
        if distance not in ("euclidean", "tci"):
            raise ValueError(f"distance must be 'euclidean' or 'tci', got {distance!r}")
        if isinstance(reference, str):
            if reference not in ("medoid", "median_duration"):
                raise ValueError(f"reference must be 'medoid', 'median_duration' or an index, got {reference!r}")
        elif isinstance(reference, bool) or not isinstance(reference, (int, np.integer)):
            raise DataError(f"align.reference must be 'medoid', 'median_duration' or an integer index, "
                            f"got {reference!r}")
        if window is not None and (isinstance(window, bool) or not isinstance(window, (int, np.integer))
                                   or window < 1):
            raise DataError(f"align.window must be an integer >= 1 (None: no band), got {window!r}")
        if n_samples is not None and (isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer))
                                      or n_samples < 2):
            raise DataError(f"align.n_samples must be an integer >= 2 (a phase needs a start and an end), "
                            f"got {n_samples!r}")
        self.distance = distance
        self.reference = reference
        self.window = window
        self.n_samples = n_samples
        self.channels = None if channels is None else list(channels)

    # ----------------------------------------------------------------- public
    def align(self, demos: Sequence[Demonstration], channels: Sequence[str] | None = None) -> list[Demonstration]:
        """Align ``demos``, comparing ``channels`` (see the class); returns new demonstrations."""
        return self.align_with_info(demos, channels).demos

    def sequence(self, demo: Demonstration, channels: Sequence[str]) -> np.ndarray:
        """The sequence DTW compares for ``demo``: ``(T, d)`` channels or the ``(T,)`` TCI."""
        try:
            Y = np.column_stack([demo.column(c) for c in channels])
        except DataError as exc:
            raise DataError(f"align.channels: {exc}") from None
        if self.distance != "tci":
            return Y
        try:
            return task_completion_index(Y)
        except DataError:
            raise DataError(f"align.distance 'tci': demonstration {demo.name!r} does not move in the channels "
                            f"{list(channels)} (zero path length), so it has no task completion index") from None

    def align_with_info(self, demos: Sequence[Demonstration],
                        channels: Sequence[str] | None = None) -> AlignmentResult:
        """Like :meth:`align`, also returning the reference, warps, distances and paths."""
        demos = list(demos)
        if not demos:
            raise DataError("align: no demonstrations given")
        if self.channels is not None:
            channels = self.channels
        elif channels is None:
            common = set.intersection(*(set(d.channels) for d in demos)) - {SOURCE_TIME}
            channels = [c for c in demos[0].channels if c in common]
        channels = list(channels)
        if not channels:
            raise DataError("align: no channels given for the DTW distance")
        seqs = [self.sequence(d, channels) for d in demos]
        ref = self._choose_reference(demos, seqs)
        t_ref = demos[ref].t
        s_ref = demos[ref].phase
        warps, dists, paths = [], [], []
        for k, d in enumerate(demos):
            if k == ref:
                path = np.column_stack([np.arange(len(d)), np.arange(len(d))])
                dist = 0.0
            else:
                gamma = cumulative_cost(seqs[ref], seqs[k], window=self.window)
                if not np.isfinite(gamma[-1, -1]):
                    raise DataError(f"align: no admissible warping path of {d.name!r} inside the window")
                dist = float(gamma[-1, -1])
                path = warping_path(gamma)
            warps.append(_warp_from_path(path, d.t, len(t_ref)))
            dists.append(dist)
            paths.append(path)
        if self.n_samples is not None:
            s = np.linspace(0.0, 1.0, int(self.n_samples))
            warps = [np.interp(s, s_ref, w) for w in warps]
        else:
            s = s_ref
        t_common = t_ref[0] + s * (t_ref[-1] - t_ref[0])
        out = []
        for d, tau in zip(demos, warps):
            chans = {c: np.interp(tau, d.t, v) for c, v in d.channels.items()}
            chans[SOURCE_TIME] = tau
            attrs = dict(d.attrs)
            attrs["aligned_to"] = demos[ref].name
            units = dict(d.units)
            units[SOURCE_TIME] = d.units.get("t", "s")
            out.append(d.replace(t=t_common, channels=chans, attrs=attrs, units=units))
        return AlignmentResult(out, ref, s, warps, np.asarray(dists), paths)

    # ---------------------------------------------------------------- helpers
    def _choose_reference(self, demos: list[Demonstration], seqs: list[np.ndarray]) -> int:
        K = len(demos)
        if isinstance(self.reference, (int, np.integer)) and not isinstance(self.reference, bool):
            if not -K <= int(self.reference) < K:
                raise DataError(f"align.reference: index {self.reference} out of range for {K} demonstrations")
            return int(self.reference) % K
        if self.reference == "median_duration":
            durations = np.array([d.duration for d in demos])
            order = np.argsort(durations, kind="stable")
            return int(order[(K - 1) // 2])
        if K <= 2:
            return 0
        D = self.pairwise_distances(seqs)
        return int(np.argmin(D.sum(axis=1)))

    def pairwise_distances(self, seqs: list[np.ndarray]) -> np.ndarray:
        """``(K, K)`` symmetric matrix of DTW distances between the sequences."""
        K = len(seqs)
        D = np.zeros((K, K))
        for a in range(K):
            for b in range(a + 1, K):
                D[a, b] = D[b, a] = dtw_distance(seqs[a], seqs[b], window=self.window)
        return D


def _warp_from_path(path: np.ndarray, t: np.ndarray, n_ref: int) -> np.ndarray:
    """``(n_ref,)`` non-decreasing times ``tau`` of a demonstration matched to each reference sample.

    ``tau(i)`` is the mean time of the demonstration samples paired with reference sample ``i``;
    a run of consecutive reference samples with the same ``tau`` (all paired with one sample) is
    replaced by a linear interpolation through the run centres, keeping both end points.
    """
    counts = np.bincount(path[:, 0], minlength=n_ref)
    tau = np.bincount(path[:, 0], weights=t[path[:, 1]], minlength=n_ref) / counts
    tau = np.maximum.accumulate(tau)  # exact monotonicity despite rounding
    starts = np.flatnonzero(np.concatenate([[True], np.diff(tau) != 0]))
    ends = np.concatenate([starts[1:], [n_ref]]) - 1
    knot_i = 0.5 * (starts + ends)
    knot_t = tau[starts]
    knot_i = np.concatenate([[0.0], knot_i, [n_ref - 1.0]])
    knot_t = np.concatenate([[t[0]], knot_t, [t[-1]]])
    return np.maximum.accumulate(np.interp(np.arange(n_ref, dtype=np.float64), knot_i, knot_t))
