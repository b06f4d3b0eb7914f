"""Reading RGB-D sequences in the common dataset layouts, one frame at a time.

:mod:`~pcseg.io.layouts.registry` holds :data:`FORMATS` (name -> reader class, in
auto-detection order) and :func:`open_sequence`, which picks the reader (``format="auto"``
tries them in that order) and returns a :class:`Sequence`: its frames are listed when it is
opened (file names, timestamps, poses) but read and validated only while iterating, one at
a time, so sequences of thousands of frames stream in constant memory. The readers are
built from :mod:`~pcseg.io.layouts.files` (folder listings), :mod:`~pcseg.io.layouts.camera`
(intrinsics), :mod:`~pcseg.io.layouts.poses`, :mod:`~pcseg.io.layouts.pairing` (colour with
depth) and :mod:`~pcseg.io.layouts.base` (:class:`FrameRef`, :class:`Sequence`,
:class:`Layout`), one module per layout:

``tum``          TUM RGB-D: ``rgb.txt`` + ``depth.txt`` associated by timestamp, or a
                 folder of ``N.png`` + ``N_depth.png`` pairs; depth / 5000.
``sevenscenes``  Microsoft 7-Scenes: ``frame-NNNNNN.color.(jpg|png)``, ``.depth.png``,
                 ``.pose.txt``; depth in mm.
``nyu_sync``     NYU Depth v2 "sync" (BTS): ``rgb_NNNNN.jpg`` + ``sync_depth_NNNNN.png``, mm.
``nyu_raw``      NYU Depth v2 raw: PPM colour + little-endian PGM Kinect disparity
                 (decoding in :mod:`~pcseg.io.layouts.pgm`).
``sunrgbd``      SUN RGB-D frame folders: ``image/``, ``depth/`` or ``depth_bfx/``,
                 ``intrinsics.txt``; depth PNG bits rotated by 3.
``slambook_pgm`` (:mod:`~pcseg.io.layouts.slambook`) ``color/N.png`` + big-endian 16-bit
                 ``depth/N.pgm`` in mm + ``pose.txt``.
``icl_nuim``     ``color/N.png`` + ``depth/N.png`` (/ 5000) + ``pose.txt``; fy < 0.
``redwood``      Open3D / Redwood: ``color/`` or ``image/`` + ``depth/`` (mm), optional
                 ``.log`` trajectory and PinholeCameraIntrinsic JSON.
``folders``      Any two folders or globs with an explicit depth scale and intrinsics
                 (never auto-detected).
"""

from __future__ import annotations

from pcseg.io.layouts.base import FrameRef, Layout, Sequence
from pcseg.io.layouts.folders import Folders
from pcseg.io.layouts.icl_nuim import ICLNUIM
from pcseg.io.layouts.nyu_raw import NYU_DEPTH, NYURaw
from pcseg.io.layouts.nyu_sync import NYU_RGB, NYUSync
from pcseg.io.layouts.pairing import associate_timestamps
from pcseg.io.layouts.pgm import nyu_disparity_to_metres
from pcseg.io.layouts.poses import check_pose, quaternion_pose
from pcseg.io.layouts.redwood import Redwood, read_redwood_log
from pcseg.io.layouts.registry import FORMATS, detect_format, list_formats, open_sequence
from pcseg.io.layouts.sevenscenes import SevenScenes
from pcseg.io.layouts.slambook import SlambookPGM
from pcseg.io.layouts.sunrgbd import SUNRGBD, sunrgbd_depth_mm
from pcseg.io.layouts.tum import TUM, TUM_CAMERAS

__all__ = [
    # registry
    "FORMATS", "list_formats", "detect_format", "open_sequence",
    # what a reader is made of
    "FrameRef", "Sequence", "Layout",
    # the readers, in detection order
    "TUM", "SevenScenes", "NYUSync", "NYURaw", "SUNRGBD", "SlambookPGM", "ICLNUIM", "Redwood",
    "Folders",
    # format helpers
    "associate_timestamps", "check_pose", "quaternion_pose", "read_redwood_log",
    "sunrgbd_depth_mm", "nyu_disparity_to_metres", "TUM_CAMERAS", "NYU_RGB", "NYU_DEPTH",
]
