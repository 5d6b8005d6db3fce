"""Local correction of the robust mode: every event, paired or not, is corrected.

After the heading + offset model ``G``, what is left of the IMU's error varies slowly
(heading drift, posture). At each paired event the correction that puts the hand exactly
on its cube is ``δ_k = O_k − G(H_k)``. The correction of the whole trajectory is

    p̂(t) = G(p(t)) + δ(t),

with ``δ`` held constant over each paired hand POI's still span (so the hand rests on the
cube for the whole dwell) and interpolated linearly in time between them (constant
before the first and after the last). An unpaired event, a rest or a hesitation thus
receives the correction of its neighbours in time rather than only the global one
(weak point 7 of the paper's method), and the motion between events keeps its measured
shape instead of being cut and re-interpolated (eq. 28–30).
"""

from __future__ import annotations

import numpy as np

from pipeline.robust.model import HeadingOffset
from pipeline.types import FloatArray, HandTrajectory


def offset_knots(
    spans: list[tuple[float, float]], deltas: list[FloatArray]
) -> tuple[FloatArray, FloatArray]:
    """Knot times (k,) and offsets (k, 3), increasing, from held spans ``(s, e)``.

    Spans are sorted by start; a span overlapping its predecessor is cut at its start.
    """
    if not spans:
        return np.zeros(0), np.zeros((0, 3))
    order = np.argsort([s for s, _ in spans], kind="stable")
    knot_t: list[float] = []
    knot_d: list[FloatArray] = []
    for k in order:
        s, e = spans[k]
        if knot_t and s <= knot_t[-1]:
            s = knot_t[-1] + 1e-6
        e = max(e, s + 1e-6)
        knot_t += [s, e]
        knot_d += [deltas[k], deltas[k]]
    return np.array(knot_t), np.array(knot_d).reshape(-1, 3)


def offsets_at(t: FloatArray, knot_t: FloatArray, knot_d: FloatArray) -> FloatArray:
    """Piecewise-linear ``δ(t)``, constant outside the knots; zeros without knots."""
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    if knot_t.shape[0] == 0:
        return np.zeros((t.shape[0], 3))
    return np.column_stack([np.interp(t, knot_t, knot_d[:, k]) for k in range(3)])


def correct_locally(
    hand: HandTrajectory,
    model: HeadingOffset,
    spans: list[tuple[float, float]],
    deltas: list[FloatArray],
) -> HandTrajectory:
    """``G(p(t)) + δ(t)`` for the whole trajectory."""
    knot_t, knot_d = offset_knots(spans, deltas)
    return HandTrajectory(
        t=hand.t.copy(), p=model.apply(hand.p) + offsets_at(hand.t, knot_t, knot_d)
    )
