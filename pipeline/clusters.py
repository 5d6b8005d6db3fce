"""DBSCAN clusters of a time series turned into POIs (eq. 5 and eq. 8)."""

from __future__ import annotations

import numpy as np
from sklearn.cluster import DBSCAN

from pipeline.types import FloatArray, IntArray, Poi


def dbscan_labels(scaled: FloatArray, epsilon: float, min_pts: int) -> IntArray:
    """Cluster labels of DBSCAN (scikit-learn); ``-1`` marks noise.

    ``min_pts`` counts the point itself, as in the original DBSCAN and scikit-learn.
    """
    if scaled.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    model = DBSCAN(eps=epsilon, min_samples=min_pts, n_jobs=1)
    return np.asarray(model.fit_predict(scaled), dtype=np.int64)


def pois_from_labels(
    t: FloatArray, p: FloatArray, labels: IntArray, object_id: int | None = None
) -> list[Poi]:
    """One POI per cluster: ``[min t, mean P, max t]`` on the original values (eq. 5)."""
    pois: list[Poi] = []
    for label in np.unique(labels):
        if label < 0:
            continue
        mask = labels == label
        pois.append(
            Poi(
                s=float(t[mask].min()),
                P=p[mask].mean(axis=0),
                e=float(t[mask].max()),
                object_id=object_id,
            )
        )
    pois.sort(key=lambda poi: poi.s)
    return pois


def merge_two(a: Poi, b: Poi) -> Poi:
    """Merge two POIs: outer time span, mean of the two positions (eq. 6)."""
    return Poi(s=min(a.s, b.s), P=(a.P + b.P) / 2, e=max(a.e, b.e), object_id=a.object_id)


def merge_group(group: list[Poi]) -> Poi:
    """Merge a cluster of POIs: outer time span, mean position (eq. 8)."""
    return Poi(
        s=min(poi.s for poi in group),
        P=np.mean([poi.P for poi in group], axis=0),
        e=max(poi.e for poi in group),
        object_id=group[0].object_id,
    )


def poi_array(pois: list[Poi]) -> FloatArray:
    """The 5-component vectors ``[s, x, y, z, e]`` of ``pois``, shape (n, 5)."""
    if not pois:
        return np.zeros((0, 5))
    return np.array([poi.vector() for poi in pois])
