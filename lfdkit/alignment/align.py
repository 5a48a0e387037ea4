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

Held-out demonstrations (:meth:`DTWAligner.fit`, :class:`DTWAlignment`): an alignment is fitted
on training demonstrations only; a new demonstration is then never warped as a whole onto the
reference (that would use its future), but it can be given a *causal* phase estimate
(:meth:`DTWAlignment.causal_phase`): open-end DTW of the samples observed so far onto the
reference, as a robot could compute it online.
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


@dataclass(frozen=True)
class DTWAlignment:
    """A DTW alignment fitted on training demonstrations (:meth:`DTWAligner.fit`).

    Attributes:
        result: the alignment of the training demonstrations (:class:`AlignmentResult`).
        reference_name: name of the reference demonstration (one of the training ones).
        sequence: the reference's DTW sequence: ``(n_ref,)`` TCI or ``(n_ref, d)`` channels.
        reference_t: ``(n_ref,)`` the reference's sample times (s).
        reference_phase: ``(n_ref,)`` its phase in ``[0, 1]``, the common phase of the aligned demos.
        channels: the channels the distance compares.
        distance: ``"euclidean"`` or ``"tci"``.
        path_length: the reference's total path length in ``channels`` (channel units), the
            normaliser of a new demonstration's causal TCI.
    """

    result: AlignmentResult
    reference_name: str
    sequence: np.ndarray
    reference_t: np.ndarray
    reference_phase: np.ndarray
    channels: list[str]
    distance: str
    path_length: float

    @property
    def demos(self) -> list[Demonstration]:
        """The aligned training demonstrations."""
        return self.result.demos

    @property
    def reference(self) -> str:
        """Name of the reference demonstration."""
        return self.reference_name

    def info(self) -> dict[str, object]:
        """What report.json records of this alignment."""
        return {"reference": self.reference_name, "distance": self.distance, "channels": list(self.channels)}

    def prefix_phase(self, demo: Demonstration, template: tuple[np.ndarray, np.ndarray] | None = None
                     ) -> np.ndarray:
        """``(T,)`` open-end DTW phase of every prefix of ``demo``: entry ``k`` is the phase best
        matched by samples ``0..k`` (Tormene et al. 2009, open-end DTW).

        The prefix ``q[0..k]`` is compared with every prefix ``r[0..i]`` of the reference
        sequence; with the cumulative matrix ``gamma`` (6.60) of (reference, demo), ``gamma[i, k]``
        is that DTW distance, so the estimate is ``phase[argmin_i gamma[i, k]]`` (ties: the
        earliest), made non-decreasing. Column ``k`` of ``gamma`` depends on samples ``0..k`` only.

        Args:
            demo: the new demonstration (its ``channels``).
            template: optional ``(phase (S,), Y (S, len(channels)))``, a trajectory on the common
                phase to match onto instead of the reference demonstration (e.g. a policy's mean
                for the new demonstration's task variables).

        With ``distance="tci"`` the prefix's TCI is its path length so far divided by the total
        path length of the reference (or template): the new demonstration's own total is not
        known until it ends. No Sakoe-Chiba band is used here: its shape depends on the new
        demonstration's length.
        """
        try:
            Y = np.column_stack([demo.column(c) for c in self.channels])
        except DataError as exc:
            raise DataError(f"align.channels: {exc}") from None
        if template is None:
            phase, ref, length = self.reference_phase, self.sequence, self.path_length
        else:
            phase = np.asarray(template[0], dtype=np.float64)
            R = np.asarray(template[1], dtype=np.float64).reshape(len(phase), -1)
            length = float(np.sum(np.linalg.norm(np.diff(R, axis=0), axis=1)))
            ref = R if self.distance != "tci" else None
        if self.distance == "tci":
            if not length > 0:
                raise DataError(f"align: the reference of the causal phase does not move in {self.channels}, "
                                "so it has no task completion index")
            if ref is None:
                ref = task_completion_index(R)
            steps = np.linalg.norm(np.diff(Y, axis=0), axis=1)
            q: np.ndarray = np.concatenate([[0.0], np.cumsum(steps)]) / length
        else:
            q = Y
        gamma = cumulative_cost(ref, q)
        best = np.argmin(gamma, axis=0)
        return np.maximum.accumulate(phase[best])

    def causal_phase(self, demo: Demonstration, template: tuple[np.ndarray, np.ndarray] | None = None
                     ) -> np.ndarray:
        """``(T,)`` phase of each sample of ``demo`` on the common phase, estimated without the
        sample itself or any later one.

        Sample 0 is at phase 0 (DTW's boundary condition); sample ``k >= 1`` is at the
        :meth:`prefix_phase` of samples ``0..k-1`` (onto ``template`` if given) advanced at the
        reference's speed by the time elapsed since sample ``k - 1``:
        ``s_k = min(1, s_{k-1}^pre + (t_k - t_{k-1}) / duration_ref)``, made non-decreasing. A
        policy evaluated at ``s_k`` therefore predicts sample ``k`` from what a robot had observed
        before it.
        """
        pre = self.prefix_phase(demo, template)
        duration = float(self.reference_t[-1] - self.reference_t[0])
        s = np.empty(len(demo))
        s[0] = 0.0
        s[1:] = np.minimum(1.0, pre[:-1] + np.diff(demo.t) / duration)
        return np.maximum.accumulate(s)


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

    def fit(self, demos: Sequence[Demonstration], channels: Sequence[str] | None = None) -> DTWAlignment:
        """Align ``demos`` (the training demonstrations only) and keep what is needed to place a
        new demonstration on their common phase (:meth:`DTWAlignment.causal_phase`)."""
        demos = list(demos)
        result = self.align_with_info(demos, channels)
        channels = self._channels(demos, channels)
        ref = demos[result.reference]
        Y = np.column_stack([ref.column(c) for c in channels])
        length = float(np.sum(np.linalg.norm(np.diff(Y, axis=0), axis=1)))
        return DTWAlignment(result=result, reference_name=ref.name, sequence=self.sequence(ref, channels),
                            reference_t=ref.t.copy(), reference_phase=ref.phase.copy(), channels=channels,
                            distance=self.distance, path_length=length)

    def _channels(self, demos: list[Demonstration], channels: Sequence[str] | None) -> list[str]:
        if self.channels is not None:
            channels = self.channels
        elif channels is None:
            common = set.intersection(*(set(d.channels) for d in demos)) - {SOURCE_TIME}
            channels = [c for c in demos[0].channels if c in common]
        channels = list(channels)
        if not channels:
            raise DataError("align: no channels given for the DTW distance")
        return channels

    def align_with_info(self, demos: Sequence[Demonstration],
                        channels: Sequence[str] | None = None) -> AlignmentResult:
        """Like :meth:`align`, also returning the reference, warps, distances and paths."""
        demos = list(demos)
        if not demos:
            raise DataError("align: no demonstrations given")
        channels = self._channels(demos, channels)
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
