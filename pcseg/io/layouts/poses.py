"""Camera poses of the layouts: validation, TUM-order quaternions, ``pose.txt`` files of
one ``tx ty tz qx qy qz qw`` line per frame, and giving those lines to the frames.

Every pose is a (4, 4) float64 camera-to-world matrix checked by :func:`check_pose`.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence as SequenceType
from pathlib import Path

import numpy as np

from pcseg.errors import InputError
from pcseg.io.layouts.files import note_read

__all__ = ["POSE_ORTHONORMAL_TOL", "check_pose", "quaternion_pose", "read_quaternion_poses",
           "looks_like_quaternion_poses", "attach_index_poses"]

log = logging.getLogger(__name__)

#: Rotation error allowed in a pose's rotation block, max |R^T R - I|.
POSE_ORTHONORMAL_TOL = 1e-3


def check_pose(pose: object, name: str) -> np.ndarray | None:
    """Validate a camera-to-world pose.

    Parameters
    ----------
    pose : (4, 4) array_like
    name : str
        Where the pose came from, for messages.

    Returns
    -------
    pose : (4, 4) float64 or None
        ``None`` (with a warning) if the source marks the pose invalid with non-finite
        values, as ScanNet-style exports do.
    """
    pose = np.asarray(pose, dtype=np.float64)
    if pose.shape != (4, 4):
        raise InputError(f"pose {name} has shape {pose.shape}; expected (4, 4)")
    if not np.isfinite(pose).all():
        log.warning("pose %s has non-finite values; treating the pose as unknown", name)
        return None
    r = pose[:3, :3]
    err = float(np.abs(r.T @ r - np.eye(3)).max())
    if err > POSE_ORTHONORMAL_TOL or np.linalg.det(r) <= 0 or \
            np.abs(pose[3] - [0, 0, 0, 1]).max() > 1e-6:
        raise InputError(f"pose {name} is not a rigid transform (rotation error {err:.2g}, "
                         f"det {np.linalg.det(r):.3g}, last row {pose[3].tolist()}); "
                         "expected [[R t] [0 0 0 1]] with R orthonormal, det +1")
    return pose


def quaternion_pose(tx: float, ty: float, tz: float, qx: float, qy: float, qz: float,
                    qw: float, name: str = "pose") -> np.ndarray:
    """4x4 camera-to-world matrix from a translation and a unit quaternion (TUM order).

    Parameters
    ----------
    tx, ty, tz : float
        Translation.
    qx, qy, qz, qw : float
        Rotation quaternion; normalised here, so it need not be unit length.
    name : str
        Where the pose came from, for messages.

    Returns
    -------
    pose : (4, 4) float64
    """
    q = np.array([qw, qx, qy, qz], dtype=np.float64)
    n = np.linalg.norm(q)
    if not np.isfinite(n) or n < 1e-6:
        raise InputError(f"{name} has quaternion (qx qy qz qw) = {[qx, qy, qz, qw]}; "
                         "expected a non-zero quaternion")
    w, x, y, z = q / n
    pose = np.eye(4)
    pose[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                    [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                    [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    pose[:3, 3] = [tx, ty, tz]
    return pose


def read_quaternion_poses(path: str | Path) -> list[np.ndarray | None]:
    """Read lines of ``tx ty tz qx qy qz qw`` (``#`` comments and blank lines skipped).

    Returns
    -------
    poses : list of (4, 4) float64 or None
        One per pose line, in file order.
    """
    poses = []
    note_read(path)
    if not Path(path).is_file():  # reading a FIFO would block forever
        raise InputError(f"pose file {str(path)!r} is not a regular file")
    try:
        lines = Path(path).read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"pose file {str(path)!r} could not be read ({exc})") from None
    for no, line in enumerate(lines, 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        try:
            vals = [float(v) for v in line.split()]
        except ValueError:
            vals = []
        if len(vals) != 7:
            raise InputError(f"pose file {str(path)!r} line {no} is {line[:60]!r}; expected 7 "
                             "numbers 'tx ty tz qx qy qz qw'")
        poses.append(check_pose(quaternion_pose(*vals, name=f"{path}:{no}"), f"{path}:{no}"))
    return poses


def looks_like_quaternion_poses(path: str | Path) -> bool:
    """True if the first pose line of ``path`` has 7 fields (without parsing the file)."""
    note_read(path)
    if not Path(path).is_file():
        return False
    try:
        with open(path) as fh:
            for line in fh:
                line = line.strip()
                if line and not line.startswith("#"):
                    return len(line.split()) == 7
    except (OSError, UnicodeDecodeError):
        return False
    return False


def attach_index_poses(refs: SequenceType, poses: SequenceType, source: str | Path) -> None:
    """Give each frame the pose of its number: line ``N - 1`` (1-based names) or ``N``.

    Frames whose names are not all numbers take the lines in order. Frames beyond the
    last line keep no pose, with one warning.

    Parameters
    ----------
    refs : list of FrameRef
        Updated in place (``ref.pose``).
    poses : list of (4, 4) float64 or None
    source : str or Path
        The pose file, for messages.
    """
    nums = [int(r.name) if r.name.isdigit() else None for r in refs]
    if all(n is not None for n in nums):
        base = 1 if min(nums) >= 1 else 0
        idx = [n - base for n in nums]
    else:
        idx = list(range(len(refs)))
    missing = 0
    for ref, i in zip(refs, idx):
        if 0 <= i < len(poses):
            ref.pose = poses[i]
        else:
            missing += 1
    if missing:
        log.warning("%s has %d poses; %d of %d frames have none", source, len(poses), missing,
                    len(refs))
