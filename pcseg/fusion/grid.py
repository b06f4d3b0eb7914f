"""A TSDF voxel map with per-voxel label evidence: :class:`LabelGrid`.

Depth and colour are fused by Open3D's tensor ``VoxelBlockGrid`` on the CPU (attributes
``tsdf``, ``weight``, ``color``; its own C++ integration). Beside them every voxel holds
``K`` float32 vote channels (attribute ``votes``): for each fused frame, the labeled
pixels (every ``label_stride``-th row and column) are lifted to 3D and add one vote for
their label to the voxel nearest to their point. A surface point's evidence is the sum of
the votes of the 2x2x2 voxels around it, so each point of the map carries the label its
frames agree on (the arg-max) and a confidence (the winning share of the votes).

Memory grows with the mapped volume (voxel blocks are allocated where surfaces are seen;
the hash map grows as needed), not with the number of frames.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import open3d as o3d
import open3d.core as o3c

from pcseg.errors import InputError

log = logging.getLogger(__name__)

__all__ = ["LabelGrid", "Surface", "evidence_labels"]

_CPU = o3c.Device("CPU:0")


@dataclass
class Surface:
    """Surface extracted from a :class:`LabelGrid`, in the grid's (world) frame.

    Attributes
    ----------
    points : (N, 3) float32, metres
    colors : (N, 3) uint8
        Fused RGB.
    normals : (N, 3) float32
        Unit normals (from the TSDF gradient).
    triangles : (T, 3) int32 or None
        Vertex indices (a mesh); None for a point cloud.
    evidence : (N, K) float32
        Summed label votes around each point.
    """

    points: np.ndarray
    colors: np.ndarray
    normals: np.ndarray
    triangles: np.ndarray | None
    evidence: np.ndarray

    @property
    def labels(self) -> np.ndarray:
        """(N,) int32 label of each point, -1 where no frame voted."""
        return evidence_labels(self.evidence)[0]

    @property
    def confidence(self) -> np.ndarray:
        """(N,) float32 share of the votes the label won (0 where no vote)."""
        return evidence_labels(self.evidence)[1]


def evidence_labels(evidence: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Label and confidence of each row of label votes.

    Parameters
    ----------
    evidence : (N, K) float
        Non-negative votes.

    Returns
    -------
    labels : (N,) int32
        Arg-max, -1 where the votes sum to 0.
    confidence : (N,) float32
        Winning votes / all votes (0 where none).
    """
    ev = np.asarray(evidence, np.float32)
    if ev.ndim != 2:
        raise InputError(f"evidence has shape {ev.shape}; expected (N, K)")
    if ev.shape[1] == 0:
        return np.full(len(ev), -1, np.int32), np.zeros(len(ev), np.float32)
    total = ev.sum(axis=1)
    labels = ev.argmax(axis=1).astype(np.int32)
    best = ev[np.arange(len(ev)), labels]
    conf = np.where(total > 0, best / np.maximum(total, 1e-12), 0.0).astype(np.float32)
    labels[total <= 0] = -1
    return labels, conf


class LabelGrid:
    """TSDF + colour + label votes in one Open3D ``VoxelBlockGrid`` (CPU).

    Parameters
    ----------
    n_labels : int
        Vote channels K (labels 0..K-1; larger labels are ignored with a warning).
    voxel_size_m : float
        Edge of a voxel in metres.
    sdf_trunc_m : float, optional
        TSDF truncation distance; default 4 voxels.
    block_resolution : int
        Voxels per block edge (8: 0.16 m blocks at 2 cm voxels).
    initial_blocks : int
        Blocks allocated at the start (the hash map grows beyond it as needed).

    Raises
    ------
    InputError
        For a voxel size, truncation or label count out of range.
    """

    def __init__(self, n_labels: int, voxel_size_m: float = 0.02,
                 sdf_trunc_m: float | None = None, block_resolution: int = 8,
                 initial_blocks: int = 2000):
        if not (np.isfinite(voxel_size_m) and 0.001 <= voxel_size_m <= 1.0):
            raise InputError(f"voxel size is {voxel_size_m} m; expected 0.001..1 m")
        if sdf_trunc_m is None:
            sdf_trunc_m = 4.0 * voxel_size_m
        if not (np.isfinite(sdf_trunc_m) and sdf_trunc_m >= voxel_size_m):
            raise InputError(f"depth truncation is {sdf_trunc_m} m; expected at least the voxel "
                             f"size ({voxel_size_m} m)")
        if int(n_labels) < 1:
            raise InputError(f"n_labels is {n_labels}; expected >= 1")
        self.n_labels = int(n_labels)
        self.voxel_size_m = float(voxel_size_m)
        self.sdf_trunc_m = float(sdf_trunc_m)
        self.block_resolution = int(block_resolution)
        self.frames = 0
        self.vbg = o3d.t.geometry.VoxelBlockGrid(
            attr_names=("tsdf", "weight", "color", "votes"),
            attr_dtypes=(o3c.float32, o3c.float32, o3c.float32, o3c.float32),
            attr_channels=((1), (1), (3), (self.n_labels)),
            voxel_size=self.voxel_size_m, block_resolution=self.block_resolution,
            block_count=int(initial_blocks), device=_CPU)

    # ---- sizes
    @property
    def n_blocks(self) -> int:
        """Allocated voxel blocks."""
        return int(self.vbg.hashmap().size())

    @property
    def n_voxels(self) -> int:
        """Allocated voxels (blocks x resolution^3)."""
        return self.n_blocks * self.block_resolution ** 3

    @property
    def memory_bytes(self) -> int:
        """Bytes of the voxel attributes held by the hash map (its capacity)."""
        per_voxel = 4 * (1 + 1 + 3 + self.n_labels)
        return int(self.vbg.hashmap().capacity()) * self.block_resolution ** 3 * per_voxel

    def _votes(self) -> np.ndarray:
        """(capacity * res^3, K) float32 view of the vote channels (re-read after growth)."""
        return self.vbg.attribute("votes").numpy().reshape(-1, self.n_labels)

    # ---- fusion
    def integrate(self, depth_m: np.ndarray, color: np.ndarray, labels: np.ndarray | None,
                  intrinsic_matrix: np.ndarray, world_from_camera: np.ndarray,
                  depth_max_m: float = 5.0, label_stride: int = 2) -> None:
        """Fuse one frame.

        Parameters
        ----------
        depth_m : (H, W) float32, metres
            0 where there is no measurement.
        color : (H, W, 3) uint8
            RGB registered to the depth.
        labels : (H, W) int32 or None
            Label indices, -1 for none; None fuses geometry and colour only.
        intrinsic_matrix : (3, 3) float64
        world_from_camera : (4, 4) float64
            Camera-to-world pose.
        depth_max_m : float
            Farther depths are not fused.
        label_stride : int
            Votes come from every ``label_stride``-th pixel in each direction.
        """
        depth = np.ascontiguousarray(depth_m, np.float32)
        depth_img = o3d.t.geometry.Image(o3c.Tensor(depth))
        color_img = o3d.t.geometry.Image(
            o3c.Tensor(np.ascontiguousarray(color, np.float32) / 255.0))
        intr = o3c.Tensor(np.asarray(intrinsic_matrix, np.float64))
        extrinsic = np.linalg.inv(np.asarray(world_from_camera, np.float64))
        ext = o3c.Tensor(extrinsic)
        blocks = self.vbg.compute_unique_block_coordinates(
            depth_img, intr, ext, 1.0, float(depth_max_m), trunc_voxel_multiplier=
            self.sdf_trunc_m / self.voxel_size_m)
        self.vbg.integrate(blocks, depth_img, color_img, intr, intr, ext, 1.0,
                           float(depth_max_m), self.sdf_trunc_m / self.voxel_size_m)
        self.frames += 1
        if labels is not None:
            self.add_votes(depth, labels, intrinsic_matrix, world_from_camera, depth_max_m,
                           label_stride)

    def add_votes(self, depth_m: np.ndarray, labels: np.ndarray, intrinsic_matrix: np.ndarray,
                  world_from_camera: np.ndarray, depth_max_m: float = 5.0,
                  label_stride: int = 2) -> int:
        """Add one frame's label votes (the parameters are :meth:`integrate`'s).

        Returns
        -------
        int
            Votes added.
        """
        depth = np.asarray(depth_m, np.float32)
        K = np.asarray(intrinsic_matrix, np.float64)
        pose = np.asarray(world_from_camera, np.float64)
        stride = max(1, int(label_stride))
        d = depth[::stride, ::stride]
        lab = np.asarray(labels)[::stride, ::stride]
        if lab.shape != d.shape:
            raise InputError(f"labels have shape {np.asarray(labels).shape}; expected the "
                             f"depth's {depth.shape}")
        ok = (d > 0) & (d <= depth_max_m) & (lab >= 0)
        if (lab >= self.n_labels).any():
            log.warning("labels >= %d are not fused (grid has %d label channels)",
                        self.n_labels, self.n_labels)
            ok &= lab < self.n_labels
        rows, cols = np.nonzero(ok)
        z = d[rows, cols].astype(np.float64)
        u = cols * stride
        v = rows * stride
        cam = np.stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z], axis=1)
        world = cam @ pose[:3, :3].T + pose[:3, 3]
        flat, found = self._voxel_index(np.rint(world / self.voxel_size_m).astype(np.int64))
        key = flat[found] * self.n_labels + lab[rows, cols][found]
        uniq, counts = np.unique(key, return_counts=True)
        votes = self._votes().reshape(-1)
        votes[uniq] += counts.astype(np.float32)
        return int(counts.sum())

    def _voxel_index(self, voxel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat voxel indices of integer voxel coordinates ((N, 3) int64), and which exist."""
        res = self.block_resolution
        block = np.floor_divide(voxel, res)
        local = voxel - block * res
        if not len(voxel):
            return np.zeros(0, np.int64), np.zeros(0, bool)
        buf, mask = self.vbg.hashmap().find(o3c.Tensor(block.astype(np.int32)))
        buf = buf.numpy().astype(np.int64)
        found = mask.numpy().astype(bool)
        flat = buf * res ** 3 + (local[:, 2] * res + local[:, 1]) * res + local[:, 0]
        return flat, found

    def evidence_at(self, points_m: np.ndarray) -> np.ndarray:
        """Label votes around points: the sum over the 2x2x2 voxels of each point's cell.

        Parameters
        ----------
        points_m : (N, 3) float, metres
            In the grid's frame.

        Returns
        -------
        (N, K) float32
        """
        pts = np.asarray(points_m, np.float64).reshape(-1, 3)
        base = np.floor(pts / self.voxel_size_m).astype(np.int64)
        votes = self._votes()
        out = np.zeros((len(pts), self.n_labels), np.float32)
        for off in np.ndindex(2, 2, 2):
            flat, found = self._voxel_index(base + np.asarray(off))
            out[found] += votes[flat[found]]
        return out

    # ---- extraction
    def mesh(self, weight_threshold: float = 1.0) -> Surface:
        """Marching-cubes triangle mesh of the TSDF with each vertex's label evidence."""
        m = self.vbg.extract_triangle_mesh(weight_threshold=float(weight_threshold))
        return self._surface(m.vertex, m.triangle.indices.numpy().astype(np.int32)
                             if "indices" in m.triangle else np.zeros((0, 3), np.int32))

    def points(self, weight_threshold: float = 1.0) -> Surface:
        """Zero-crossing point cloud of the TSDF with each point's label evidence."""
        pc = self.vbg.extract_point_cloud(weight_threshold=float(weight_threshold))
        return self._surface(pc.point, None)

    def _surface(self, attrs, triangles) -> Surface:
        def get(name, width):
            if name in attrs:
                return attrs[name].numpy().reshape(-1, width)
            return np.zeros((0, width), np.float32)
        pts = get("positions", 3).astype(np.float32)
        cols = get("colors", 3)
        if len(cols) != len(pts):
            cols = np.zeros((len(pts), 3), np.float32)
        nrm = get("normals", 3)
        if len(nrm) != len(pts):
            nrm = np.zeros((len(pts), 3), np.float32)
        nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
        rgb = np.clip(np.rint(cols * 255.0), 0, 255).astype(np.uint8)
        return Surface(pts, rgb, nrm.astype(np.float32), triangles, self.evidence_at(pts))
