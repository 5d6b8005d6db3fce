"""DBSCAN clusters of a time series turned into POIs (eq. 5 and eq. 8)."""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components
from sklearn.cluster import DBSCAN
from sklearn.neighbors import NearestNeighbors

from pipeline.types import FloatArray, IntArray, Poi


def dbscan_labels(scaled: FloatArray, epsilon: float, min_pts: int) -> IntArray:
    """Cluster labels of DBSCAN (scikit-learn); ``-1`` marks noise.

    ``min_pts`` counts the point itself, as in the original DBSCAN and scikit-learn.
    """
    if scaled.shape[0] == 0:
        return np.zeros(0, dtype=np.int64)
    model = DBSCAN(eps=epsilon, min_samples=min_pts, n_jobs=1)
    return np.asarray(model.fit_predict(scaled), dtype=np.int64)


def dbscan_labels_multi(
    scaled: FloatArray, epsilons: tuple[float, ...], min_pts: int
) -> list[IntArray]:
    """DBSCAN labels for each ε of a list, on the same points.

    The ε sweep of II-B-2 runs DBSCAN many times on the same (long) trajectory, so the
    neighbourhoods are searched once, at the largest ε, into a sparse distance graph
    (scikit-learn), and each ε is then DBSCAN on that graph: core points have at least
    ``min_pts`` neighbours within ε (themselves included), clusters are the connected
    components of the core points (``scipy.sparse.csgraph``), and a border point joins
    the cluster of its nearest core point. Running scikit-learn's DBSCAN per ε searches
    the neighbourhoods again every time, which dominates the cost of long takes; the
    clusters are the same (a test checks this against scikit-learn).
    """
    n = scaled.shape[0]
    if n == 0:
        return [np.zeros(0, dtype=np.int64) for _ in epsilons]
    graph = (
        NearestNeighbors(radius=max(epsilons))
        .fit(scaled)
        .radius_neighbors_graph(scaled, mode="distance", sort_results=True)
    )
    rows = np.repeat(np.arange(n), np.diff(graph.indptr))
    out: list[IntArray] = []
    for epsilon in epsilons:
        keep = graph.data <= epsilon
        r, c, d = rows[keep], graph.indices[keep], graph.data[keep]
        degree = np.bincount(r, minlength=n)  # the point itself is in its own row
        core = degree >= min_pts
        labels = np.full(n, -1, dtype=np.int64)
        core_edges = core[r] & core[c]
        if core.any():
            core_index = np.cumsum(core) - 1
            m = int(core.sum())
            adjacency = csr_matrix(
                (
                    np.ones(int(core_edges.sum())),
                    (core_index[r[core_edges]], core_index[c[core_edges]]),
                ),
                shape=(m, m),
            )
            _, component = connected_components(adjacency, directed=False)
            labels[core] = component
            # Border points: non-core with a core neighbour; the nearest core decides.
            border = ~core[r] & core[c]
            if border.any():
                br, bc, bd = r[border], c[border], d[border]
                order = np.lexsort((bd, br))
                br, bc = br[order], bc[order]
                first = np.concatenate([[True], br[1:] != br[:-1]])
                labels[br[first]] = labels[bc[first]]
        out.append(labels)
    return out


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
