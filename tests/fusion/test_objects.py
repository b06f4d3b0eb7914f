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


def _plane_grid(n, step=0.02):
    """An n x n vertex grid in the z = 0 plane, two triangles per cell."""
    ii, jj = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    pts = np.stack([ii.ravel() * step, jj.ravel() * step, np.zeros(n * n)], 1)
    idx = ii * n + jj
    a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[:-1, 1:], idx[1:, 1:]
    tris = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3),
                           np.stack([b, d, c], -1).reshape(-1, 3)])
    return pts, tris


def test_smoothed_normals_come_back_to_the_plane():
    from pcseg.fusion.objects import smooth_normals
    pts, tris = _plane_grid(40)
    rng = np.random.default_rng(1)
    noisy = np.array([0, 0, 1.0]) + rng.normal(0, 0.4, (len(pts), 3))
    noisy /= np.linalg.norm(noisy, axis=1, keepdims=True)
    before = np.degrees(np.arccos(np.clip(noisy[:, 2], -1, 1)))
    out = smooth_normals(noisy, tris, rounds=3)
    after = np.degrees(np.arccos(np.clip(out[:, 2], -1, 1)))
    assert out.shape == noisy.shape and out.dtype == np.float32
    assert np.allclose(np.linalg.norm(out, axis=1), 1, atol=1e-5)
    assert np.median(after) < 0.4 * np.median(before)
    assert np.array_equal(smooth_normals(noisy, tris, rounds=0), noisy.astype(np.float32))
