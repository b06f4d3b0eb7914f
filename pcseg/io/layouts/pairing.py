"""How the layouts pair each colour image with its depth map: by timestamp
(:func:`associate_timestamps`, TUM and NYU raw), by the number in two file-name patterns
(:class:`NumberedPairs`, 7-Scenes and NYU sync) or by file stem across a colour and a depth
subfolder (:func:`subfolder_frames`, slambook, ICL-NUIM and Redwood).
"""

from __future__ import annotations

import logging
import re
from pathlib import Path

import numpy as np

from pcseg.errors import InputError
from pcseg.io.images import COLOR_SUFFIXES
from pcseg.io.layouts.base import FrameRef, Layout
from pcseg.io.layouts.files import describe_folder, files_with_suffix, listing, natural_key

__all__ = ["IMAGE_SUFFIXES", "associate_timestamps", "sorted_refs", "NumberedPairs",
           "subfolder_frames"]

log = logging.getLogger(__name__)

#: Suffixes of the colour images the layouts list.
IMAGE_SUFFIXES = COLOR_SUFFIXES


def associate_timestamps(first: object, second: object, max_dt_s: float = 0.02,
                         offset_s: float = 0.0) -> list[tuple[int, int]]:
    """Match two lists of timestamps like TUM's ``associate.py``.

    Candidate pairs closer than ``max_dt_s`` are taken greedily, closest first, each
    timestamp used at most once.

    Parameters
    ----------
    first, second : (N,) and (M,) float
        Timestamps in seconds.
    max_dt_s : float
        Largest accepted difference.
    offset_s : float
        Added to ``second`` before comparing.

    Returns
    -------
    pairs : list of (int, int)
        Indices into ``first`` and ``second``, in increasing order of ``first``.
    """
    a = np.asarray(first, dtype=np.float64)
    b = np.asarray(second, dtype=np.float64) + offset_s
    order = np.argsort(b, kind="stable")
    bs = b[order]
    cand = []
    lo = np.searchsorted(bs, a - max_dt_s, side="left")
    hi = np.searchsorted(bs, a + max_dt_s, side="right")
    for i in range(len(a)):
        for k in range(lo[i], hi[i]):
            d = abs(a[i] - bs[k])
            if d < max_dt_s:
                cand.append((d, i, int(order[k])))
    cand.sort()
    used_a, used_b, pairs = set(), set(), []
    for _, i, j in cand:
        if i not in used_a and j not in used_b:
            used_a.add(i)
            used_b.add(j)
            pairs.append((i, j))
    pairs.sort()
    return pairs


def sorted_refs(refs: list[FrameRef]) -> list[FrameRef]:
    """``refs`` in natural order of their names."""
    return sorted(refs, key=lambda r: natural_key(r.name))


class NumberedPairs(Layout):
    """A layout of colour and depth files numbered by the first group of two patterns.

    Subclasses set ``_color`` and ``_depth`` (compiled patterns whose group 1 is the
    frame number); a folder is detected when both match at least one file.
    """

    _color: re.Pattern | None = None
    _depth: re.Pattern | None = None

    @classmethod
    def _numbered(cls, path: Path) -> tuple[dict[str, str], dict[str, str]]:
        """{number: colour file name}, {number: depth file name}."""
        files, _ = listing(path)
        colors = {m.group(1): f for f in files if (m := cls._color.match(f))}
        depths = {m.group(1): f for f in files if (m := cls._depth.match(f))}
        return colors, depths

    @classmethod
    def detect(cls, path: str | Path) -> bool:
        colors, depths = cls._numbered(path)
        return bool(colors) and bool(depths)


def subfolder_frames(path: Path, color_dirs: tuple[str, ...], depth_dir: str,
                     depth_suffixes: tuple[str, ...],
                     stem_re: re.Pattern | None = None) -> tuple[list[FrameRef], str]:
    """Pair colour and depth images of two subfolders by file stem.

    Parameters
    ----------
    path : Path
        The sequence folder.
    color_dirs : tuple of str
        Names the colour subfolder may have, first found wins.
    depth_dir : str
        Name of the depth subfolder.
    depth_suffixes : tuple of str
        Suffixes of the depth files.
    stem_re : re.Pattern, optional
        Only stems it matches are listed.

    Returns
    -------
    refs : list of FrameRef
        Sorted by name. Stems with only one of the two files are listed (and skipped when
        read); with no common stem but equal counts, files pair in sorted order.
    color_dir : str
        The colour subfolder found.
    """
    _, dirs = listing(path)
    cdir = next((d for d in color_dirs if d in dirs), None)
    if cdir is None or depth_dir not in dirs:
        raise InputError(f"folder {str(path)!r} needs a "
                         f"{' or '.join(d + '/' for d in color_dirs)} and a {depth_dir}/ "
                         f"subfolder; it holds {describe_folder(path)}")
    colors = {p.stem: p for p in files_with_suffix(path / cdir, IMAGE_SUFFIXES)}
    depths = {p.stem: p for p in files_with_suffix(path / depth_dir, depth_suffixes)}
    if stem_re is not None:
        colors = {k: v for k, v in colors.items() if stem_re.match(k)}
        depths = {k: v for k, v in depths.items() if stem_re.match(k)}
    if not colors or not depths:
        raise InputError(f"folder {str(path)!r} has {len(colors)} colour images in {cdir}/ and "
                         f"{len(depths)} depth images ({', '.join(depth_suffixes)}) in "
                         f"{depth_dir}/; expected at least one of each")
    common = set(colors) & set(depths)
    if common:
        stems = set(colors) | set(depths)
        if len(common) < len(stems):
            log.info("%s: %d colour and %d depth images; %d without a partner are listed and "
                     "will be skipped", path.name, len(colors), len(depths),
                     len(stems) - len(common))
        refs = [FrameRef(s, colors.get(s, path / cdir / (s + ".png")),
                         depths.get(s, path / depth_dir / (s + ".png"))) for s in stems]
        return sorted_refs(refs), cdir
    if len(colors) == len(depths):
        log.info("%s: colour and depth file names differ; pairing them in sorted order",
                 path.name)
        cs = sorted(colors.values(), key=lambda p: natural_key(p.name))
        ds = sorted(depths.values(), key=lambda p: natural_key(p.name))
        return [FrameRef(c.stem, c, d) for c, d in zip(cs, ds)], cdir
    raise InputError(f"folder {str(path)!r}: the {len(colors)} colour and {len(depths)} depth "
                     "file names share no stem and their counts differ; expected matching "
                     "names")
