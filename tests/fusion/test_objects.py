"""Connected labeled regions of a mesh and submeshes."""

import numpy as np
import pytest

from pcseg.fusion import mesh_components, submesh, vertex_areas


def _strip(n):
    """A strip of 2n triangles over 2(n+1) vertices along x."""
    top = np.stack([np.arange(n + 1), np.ones(n + 1), np.zeros(n + 1)], 1)
    bottom = np.stack([np.arange(n + 1), np.zeros(n + 1), np.zeros(n + 1)], 1)
    pts = np.concatenate([bottom, top]).astype(float)
    tris = []
    for i in range(n):
        tris += [(i, i + 1, n + 1 + i), (i + 1, n + 2 + i, n + 1 + i)]
    return pts, np.array(tris)


def test_components_split_by_label_and_by_gaps():
    pts, tris = _strip(6)
    labels = np.zeros(len(pts), int)
    x = pts[:, 0]
    labels[(x >= 2) & (x <= 3)] = 1      # a band of label 1 splits label 0 in two
    labels[x == 6] = -1
    comp = mesh_components(labels, tris)
    assert (comp[labels == -1] == -1).all()
    assert len(np.unique(comp[labels == 1])) == 1
    left, right = comp[(labels == 0) & (x < 2)], comp[(labels == 0) & (x > 3)]
    assert len(set(left)) == 1 and len(set(right)) == 1 and left[0] != right[0]
    # Ids by decreasing size: the largest region is 0.
    sizes = np.bincount(comp[comp >= 0])
    assert (np.diff(sizes) <= 0).all()


def test_submesh_and_areas():
    pts, tris = _strip(4)
    areas = vertex_areas(pts, tris)
    assert areas.sum() == pytest.approx(4.0)
    verts, sub = submesh(pts[:, 0] <= 2, tris)
    assert len(sub) == 4 and sub.max() < len(verts)
    assert vertex_areas(pts[verts], sub).sum() == pytest.approx(2.0)
