"""Connected labeled regions of a map's mesh and mesh helpers: :func:`mesh_components`,
:func:`submesh`, :func:`vertex_areas`, :func:`smooth_normals`."""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

__all__ = ["mesh_components", "submesh", "vertex_areas", "smooth_normals"]


def vertex_areas(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """(N,) float64 surface area (m^2) each vertex stands for: a third of its triangles'."""
    p = np.asarray(points, np.float64)
    t = np.asarray(triangles, np.int64).reshape(-1, 3)
    out = np.zeros(len(p))
    if not len(t):
        return out
    a = 0.5 * np.linalg.norm(np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]]), axis=1)
    for k in range(3):
        out += np.bincount(t[:, k], weights=a / 3, minlength=len(p))
    return out


def _edges(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The (E,) int64 end vertices of each triangle's three edges (an edge shared by two
    triangles appears twice)."""
    t = np.asarray(triangles, np.int64).reshape(-1, 3)
    return (np.concatenate([t[:, 0], t[:, 1], t[:, 2]]),
            np.concatenate([t[:, 1], t[:, 2], t[:, 0]]))


def smooth_normals(normals: np.ndarray, triangles: np.ndarray, rounds: int = 4) -> np.ndarray:
    """Vertex normals averaged over their mesh neighbours, ``rounds`` times.

    Each round replaces a normal by the sum of its own and its edge neighbours' and
    normalises it; after ``r`` rounds a normal averages a patch of about ``r`` vertices'
    radius (``r`` voxels). Far from the cameras the fused depth noise makes the TSDF
    surface bumpy and its gradient normals tilt by tens of degrees on a flat wall; the
    patch average brings them back to the plane's.

    Parameters
    ----------
    normals : (N, 3) float
        Unit normals.
    triangles : (T, 3) int
    rounds : int
        0 returns a copy.

    Returns
    -------
    (N, 3) float32
        Unit normals (a vertex whose neighbourhood sums to zero keeps its own).
    """
    n = np.asarray(normals, np.float64).reshape(-1, 3)
    out = n.copy()
    a, b = _edges(triangles)
    if rounds <= 0 or not len(a):
        return out.astype(np.float32)
    a = np.concatenate([a, np.arange(len(n))])
    b = np.concatenate([b, np.arange(len(n))])
    graph = coo_matrix((np.ones(len(a), np.float64), (a, b)), shape=(len(n), len(n))).tocsr()
    graph = graph + graph.T  # every edge both ways (the diagonal twice: a vertex's own weight)
    for _ in range(int(rounds)):
        s = graph @ out
        norm = np.linalg.norm(s, axis=1, keepdims=True)
        out = np.where(norm > 1e-9, s / np.maximum(norm, 1e-12), out)
    return out.astype(np.float32)


def mesh_components(labels: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Connected regions of equal label on a mesh.

    Parameters
    ----------
    labels : (N,) int
        Vertex labels, -1 for none.
    triangles : (T, 3) int

    Returns
    -------
    (N,) int32
        Region id per vertex (0.. in order of decreasing size), -1 for unlabeled
        vertices.
    """
    labels = np.asarray(labels)
    n = len(labels)
    a, b = _edges(triangles)
    keep = (labels[a] == labels[b]) & (labels[a] >= 0)
    graph = coo_matrix((np.ones(int(keep.sum()), np.int8), (a[keep], b[keep])), shape=(n, n))
    _, comp = connected_components(graph, directed=False)
    comp = comp.astype(np.int64)
    comp[labels < 0] = -1
    valid = comp >= 0
    sizes = np.bincount(comp[valid], minlength=int(comp.max(initial=-1)) + 1)
    # Renumber by decreasing size (ties by first vertex), so ids are stable and meaningful.
    order = np.lexsort((np.arange(len(sizes)), -sizes))
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    out = np.full(n, -1, np.int32)
    out[valid] = rank[comp[valid]]
    return out


def submesh(selected: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The vertices and triangles of a vertex selection.

    Parameters
    ----------
    selected : (N,) bool
    triangles : (T, 3) int

    Returns
    -------
    vertices : (M,) int64
        Indices of the selected vertices (in order).
    triangles : (S, 3) int32
        Triangles with all three vertices selected, renumbered into ``vertices``.
    """
    selected = np.asarray(selected, bool)
    t = np.asarray(triangles, np.int64).reshape(-1, 3)
    vertices = np.flatnonzero(selected)
    index = np.full(len(selected), -1, np.int64)
    index[vertices] = np.arange(len(vertices))
    keep = selected[t].all(axis=1)
    return vertices, index[t[keep]].astype(np.int32)
