"""16-bit PGM depth as the layouts store it: NYU raw's little-endian Kinect disparity, or
big-endian millimetres (slambook); :func:`pgm_decoder` tells them apart by value range.
"""

from __future__ import annotations

import logging

import numpy as np

from pcseg.errors import InputError, check_choice
from pcseg.io.images import read_depth_raw, swap_bytes
from pcseg.io.layouts.base import DepthDecoder, FrameRef, scale_decoder

__all__ = ["NYU_DISPARITY_MISSING", "NYU_DEPTH_PARAM_1", "NYU_DEPTH_PARAM_2",
           "nyu_disparity_to_metres", "pgm_encoding", "pgm_decoder"]

log = logging.getLogger(__name__)

# NYU Depth v2 Kinect disparity constants (NYU toolbox depth_rel2depth_abs.m).
NYU_DISPARITY_MISSING = 2047
NYU_DEPTH_PARAM_1 = 351.3
NYU_DEPTH_PARAM_2 = 1092.5


def nyu_disparity_to_metres(disparity: np.ndarray) -> np.ndarray:
    """Kinect v1 disparity (NYU raw, after the byte swap) to metres.

    ``depth_m = 351.3 / (1092.5 - d)`` (NYU toolbox ``depth_rel2depth_abs``); 2047 and
    values at or beyond 1092.5 are missing (0).

    Parameters
    ----------
    disparity : (H, W) uint16

    Returns
    -------
    depth_m : (H, W) float32
    """
    d = np.asarray(disparity).astype(np.float64)
    valid = (d < NYU_DISPARITY_MISSING) & (d < NYU_DEPTH_PARAM_2 - 1e-3)
    out = np.zeros(d.shape, dtype=np.float32)
    out[valid] = NYU_DEPTH_PARAM_1 / (NYU_DEPTH_PARAM_2 - d[valid])
    return out


def pgm_encoding(raw: np.ndarray, name: str) -> str:
    """'disparity' if a PGM read big-endian holds byte-swapped Kinect disparity, else 'mm'.

    Parameters
    ----------
    raw : (H, W) uint16
        Samples as read (big-endian).
    name : str
        The file, for messages.

    Returns
    -------
    encoding : {'disparity', 'mm'}
    """
    nz = raw[raw > 0]
    if nz.size == 0:
        raise InputError(f"depth file {name} is all zero; cannot tell its encoding")
    swapped = swap_bytes(nz)
    if np.mean(swapped <= NYU_DISPARITY_MISSING) > 0.95:
        return "disparity"
    med = float(np.median(nz)) / 1000.0
    if 0.1 <= med <= 20.0:
        return "mm"
    raise InputError(f"depth file {name} holds samples (median {np.median(nz):.0f}, swapped "
                     f"median {np.median(swapped):.0f}) that are neither little-endian Kinect "
                     "disparity (<= 2047 after a byte swap) nor big-endian millimetres; "
                     "pass encoding='disparity' or 'mm'")


def pgm_decoder(encoding: str, refs: list[FrameRef], what: str) -> tuple[DepthDecoder, str]:
    """Depth decoder for 16-bit PGM: 'disparity' (little-endian NYU), 'mm' (big-endian).

    Parameters
    ----------
    encoding : {'auto', 'disparity', 'mm'}
        'auto' reads the first readable of the first five depth files to decide.
    refs : list of FrameRef
    what : str
        The sequence, for messages.

    Returns
    -------
    decode : DepthDecoder
    encoding : {'disparity', 'mm'}
    """
    check_choice(f"{what} encoding", encoding, ["auto", "disparity", "mm"])
    if encoding == "auto":
        for ref in refs[:5]:
            try:
                raw = read_depth_raw(ref.depth_path)
            except InputError:
                continue
            encoding = pgm_encoding(raw, repr(str(ref.depth_path)))
            break
        else:
            raise InputError(f"none of the first {min(5, len(refs))} depth files of {what} "
                             f"(first {str(refs[0].depth_path)!r}) could be read to tell their "
                             "encoding; pass encoding='disparity' or 'mm'")
        log.info("%s depth PGM encoding: %s", what, encoding)

    if encoding == "disparity":
        def decode(raw, ref):
            if raw.dtype != np.uint16:
                raise InputError(f"depth file {str(ref.depth_path)!r} has dtype {raw.dtype}; "
                                 "expected 16-bit Kinect disparity")
            return nyu_disparity_to_metres(swap_bytes(raw)), 1.0
        return decode, encoding
    return scale_decoder(1000.0), encoding
