"""Procedural textures of the synthetic rooms: the base colour of every surface hit.

Wood planks, tiles or carpet on the floor, a faint paint variation and an optional
skirting board on the walls, and per-box patterns (plain, wood grain, drawer lines, a
framed picture), all from :attr:`pcseg.synth.Room.texture` and the hit points, so a
surface looks the same from every view.
"""

from __future__ import annotations

import math

import numpy as np

from pcseg.synth.classes import CEILING, FLOOR, WALL
from pcseg.synth.room import Room


def _hash01(*keys: np.ndarray | float) -> np.ndarray:
    """Deterministic pseudo-random numbers in [0, 1) from integer-valued arrays."""
    acc = np.zeros(np.broadcast(*keys).shape) if len(keys) > 1 else np.zeros(np.shape(keys[0]))
    for i, k in enumerate(keys):
        acc = acc + np.asarray(k, dtype=np.float64) * (12.9898 + 65.233 * i)
    x = np.sin(acc + 0.5) * 43758.5453
    return x - np.floor(x)


def albedo(room: Room, points: np.ndarray, classes: np.ndarray, instances: np.ndarray,
           hit: np.ndarray) -> np.ndarray:
    """Per-pixel base colour with the procedural textures.

    Parameters
    ----------
    room : pcseg.synth.Room
    points : (H, W, 3) float32
        World coordinates of the surface hit by each pixel's ray.
    classes : (H, W) uint8
        Class id of the surface hit (:data:`pcseg.synth.CLASS_NAMES`).
    instances : (H, W) int32
        Instance id of the surface hit.
    hit : (H, W) bool
        Whether the ray hit a surface.

    Returns
    -------
    (H, W, 3) float32
        Albedo, RGB in 0..1; 0 where nothing was hit.
    """
    tex = room.texture
    f32 = np.float32
    alb = room.instance_colors.astype(f32)[instances]
    x, y, z = points[..., 0], points[..., 1], points[..., 2]
    off = tex["hash_offset"]

    # Smooth low-frequency variation, shared by all surfaces.
    wave = np.zeros(x.shape, f32)
    for f, p in zip(tex["wave_freq"], tex["wave_phase"]):
        wave += np.sin(points @ f.astype(f32) + f32(p))
    wave /= f32(len(tex["wave_phase"]))

    m = classes == FLOOR
    if m.any():
        a = tex["floor_axis_rad"]
        u = math.cos(a) * x[m] + math.sin(a) * y[m]
        v = -math.sin(a) * x[m] + math.cos(a) * y[m]
        if room.floor_pattern == "wood":
            w, length = tex["plank_width_m"], tex["plank_length_m"]
            k = np.floor(v / w)
            shift = _hash01(k, off) * length
            j = np.floor((u + shift) / length)
            tone = 0.82 + 0.36 * _hash01(k, j + off)
            grain = 1 + 0.06 * np.sin(2 * math.pi * (v * 45 + 1.5 * np.sin(u * 3 + k)))
            fv, fu = v / w - k, (u + shift) / length - j
            seam = (np.minimum(fv, 1 - fv) * w < 0.002) | (np.minimum(fu, 1 - fu) * length < 0.002)
            shade = tone * grain * np.where(seam, 0.55, 1.0)
        elif room.floor_pattern == "tiles":
            s = tex["tile_m"]
            i, j = np.floor(u / s), np.floor(v / s)
            fu, fv = u / s - i, v / s - j
            grout = (np.minimum(fu, 1 - fu) * s < 0.004) | (np.minimum(fv, 1 - fv) * s < 0.004)
            shade = (1 + 0.06 * ((i + j) % 2 - 0.5) + 0.05 * (_hash01(i, j + off) - 0.5))
            shade = np.where(grout, 0.6, shade)
        else:
            i, j = np.floor(u / 0.015), np.floor(v / 0.015)
            shade = 1 + 0.16 * (_hash01(i, j + off) - 0.5) + 0.05 * wave[m]
        alb[m] *= shade[:, None]

    m = classes == WALL
    if m.any():
        alb[m] *= (1 + 0.035 * wave[m])[:, None]
        if tex["skirting_m"] > 0:
            sk = m & (z < tex["skirting_m"])
            alb[sk] = tex["skirting_color"]

    m = classes == CEILING
    if m.any():
        alb[m] *= (1 + 0.01 * wave[m])[:, None]

    for b in room.boxes:
        m = instances == b.instance
        if not m.any():
            continue
        pat = tex["box_patterns"][b.instance]
        loc = b.world_to_local(points[m])
        if pat == "grain":
            shade = 1 + 0.07 * np.sin(2 * math.pi * (loc[:, 1] * 30 + 2 * np.sin(loc[:, 0] * 4)))
        elif pat == "drawers":
            pitch_m = 0.28
            fz = loc[:, 2] / pitch_m
            line = np.abs(fz - np.round(fz)) * pitch_m < 0.006
            shade = np.where(line & (loc[:, 2] < b.size_m[2] - 0.01), 0.5, 1.0)
        elif pat == "picture":
            f = tex["picture_freq"][b.instance]
            shade = 0.75 + 0.25 * np.sin(loc[:, 0] * f[0]) * np.cos(loc[:, 2] * f[1])
            frame_m = 0.03
            border = (np.abs(loc[:, 0]) > b.size_m[0] / 2 - frame_m) | \
                (loc[:, 2] < frame_m) | (loc[:, 2] > b.size_m[2] - frame_m)
            shade = np.where(border, 0.3, shade)
        else:
            shade = 1 + 0.02 * wave[m]
        alb[m] *= shade[:, None]
    alb[~hit] = 0.0
    return np.clip(alb, f32(0.0), f32(1.0))
