"""Euclidean cluster extraction on a KD-tree (thesis 6.2.4, algorithm 4).

A cluster is a connected component of the graph joining points closer than ``tolerance``
(single linkage, as PCL's EuclideanClusterExtraction; not DBSCAN), kept if it holds
[min_size, max_size] points. `euclidean_clusters` is the fast version (one KD-tree pair query
and sparse connected components); `euclidean_clusters_reference` is algorithm 4 line by line,
kept to check it. Both return clusters as sorted index arrays, ordered by their smallest
index.

Derivations and findings: docs/chapter6.md#euclidean-clustering
"""

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from hoap_drake.errors import DataError


def _check(points, tolerance, min_size, max_size) -> np.ndarray:
    P = np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3:
        raise DataError(f"euclidean clustering: points have shape {P.shape}; give N x 3")
    if not tolerance > 0:
        raise DataError(f"euclidean clustering: tolerance must be > 0 m, got {tolerance}")
    if not 1 <= min_size <= max_size:
        raise DataError(f"euclidean clustering: need 1 <= min_size ({min_size}) <= max_size "
                        f"({max_size})")
    return P


def euclidean_clusters(points, tolerance: float, min_size: int = 1,
                       max_size: int = 10 ** 9, tree: cKDTree | None = None) -> list[np.ndarray]:
    """Clusters of `points` (N x 3): connected components of the `tolerance` graph."""
    P = _check(points, tolerance, min_size, max_size)
    n = len(P)
    if n == 0:
        return []
    tree = tree if tree is not None else cKDTree(P)
    pairs = tree.query_pairs(tolerance, output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])),
                       shape=(n, n))
    n_comp, labels = connected_components(graph, directed=False)
    order = np.argsort(labels, kind="stable")
    counts = np.bincount(labels, minlength=n_comp)
    groups = np.split(order, np.cumsum(counts)[:-1])
    keep = [g for g in groups if min_size <= len(g) <= max_size]
    keep.sort(key=lambda g: g[0])
    return keep


def euclidean_clusters_reference(points, tolerance: float, min_size: int = 1,
                                 max_size: int = 10 ** 9) -> list[np.ndarray]:
    """Algorithm 4 as written: a queue per cluster, grown by KD-tree radius searches."""
    P = _check(points, tolerance, min_size, max_size)
    tree = cKDTree(P) if len(P) else None
    processed = np.zeros(len(P), dtype=bool)
    clusters = []
    for i in range(len(P)):
        if processed[i]:
            continue
        queue = [i]
        processed[i] = True
        j = 0
        while j < len(queue):
            for k in tree.query_ball_point(P[queue[j]], tolerance):
                if not processed[k]:
                    processed[k] = True
                    queue.append(k)
            j += 1
        if min_size <= len(queue) <= max_size:
            clusters.append(np.array(sorted(queue)))
    return clusters
