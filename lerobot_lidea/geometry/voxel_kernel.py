"""numba kernel of ``voxel.depth_to_voxels``: unproject -> crop -> voxel sums in one pass over the pixels.

Imported only by ``voxel.depth_to_voxels`` (importing this module imports numba). Compiled on first use and
cached on disk (``cache=True``); one specialisation per depth dtype (float32 / float64) and colour dtype.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _hash_cell(cx: int, cy: int, cz: int, mask: int) -> int:
    h = (cx * 0x9E3779B1) ^ (cy * 0x85EBCA77) ^ (cz * 0xC2B2AE3D)
    return (h ^ (h >> 17)) & mask


@numba.njit(cache=True, nogil=True)
def _insert(
    table: np.ndarray, cells: np.ndarray, num_voxels: int, cx: int, cy: int, cz: int
) -> tuple[int, bool]:
    """Voxel id of cell (cx, cy, cz) in the open-addressing ``table`` (-1 = free); new cells get
    ``num_voxels``. Returns ``(voxel, is_new)``."""
    mask = len(table) - 1
    slot = _hash_cell(cx, cy, cz, mask)
    while True:
        voxel = table[slot]
        if voxel < 0:
            table[slot] = num_voxels
            cells[num_voxels, 0], cells[num_voxels, 1], cells[num_voxels, 2] = cx, cy, cz
            return num_voxels, True
        if cells[voxel, 0] == cx and cells[voxel, 1] == cy and cells[voxel, 2] == cz:
            return voxel, False
        slot = (slot + 1) & mask


@numba.njit(cache=True, nogil=True)
def _rehash(cells: np.ndarray, num_voxels: int, size: int) -> np.ndarray:
    table = np.full(size, -1, dtype=np.int32)
    mask = size - 1
    for voxel in range(num_voxels):
        slot = _hash_cell(cells[voxel, 0], cells[voxel, 1], cells[voxel, 2], mask)
        while table[slot] >= 0:
            slot = (slot + 1) & mask
        table[slot] = voxel
    return table


@numba.njit(cache=True, nogil=True)
def fused_voxel_means(
    depth: np.ndarray,
    ray_x: np.ndarray,
    ray_y: np.ndarray,
    ray_z: np.ndarray,
    t: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    inverse_voxel: np.float32,
    rgb: np.ndarray,
    has_rgb: bool,
    rgb_scale: np.float32,
    excluded: np.ndarray,
    has_excluded: bool,
    table_size: int,
) -> tuple[np.ndarray, np.ndarray, int, int, int, float]:
    """Voxel means of the valid, not excluded, in-box pixels: ``(points, colors, num_valid, num_excluded,
    num_cropped, min_negative)`` (``min_negative`` < 0: the most negative finite depth, an input error).

    ``table_size`` (a power of two) is the initial hash size, a speed hint. Points are summed in float64 in
    row-major pixel order, each voxel's run of consecutive points in registers (the same additions, in the
    same order, as ``np.bincount``); a new run first tries the voxel of the point above.
    """
    height, width = depth.shape
    max_voxels = height * width
    cells = np.empty((max_voxels, 3), dtype=np.int64)
    sums = np.empty((max_voxels, 6), dtype=np.float64)
    counts = np.empty(max_voxels, dtype=np.int64)
    table = np.full(table_size, -1, dtype=np.int32)
    upper = np.full(width, -1, dtype=np.int64)  # voxel of the point above, per column
    num_voxels = num_valid = num_excluded = num_cropped = 0
    min_negative = 0.0
    tx, ty, tz = t[0], t[1], t[2]
    lx, ly, lz, hx, hy, hz = lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]
    for v in range(height):
        # The current run: voxel ``run`` (cell rx, ry, rz) with its sums and count in registers.
        run = -1
        rx = ry = rz = np.int64(0)
        s0 = s1 = s2 = s3 = s4 = s5 = 0.0
        n = 0
        for u in range(width):
            d = depth[v, u]
            if not (d > 0 and d < np.inf):
                if d < 0 and d > -np.inf and d < min_negative:
                    min_negative = d
                continue
            num_valid += 1
            if has_excluded and excluded[v, u]:
                num_excluded += 1
                continue
            i = v * width + u
            z = np.float32(d)
            px = ray_x[i] * z + tx
            py = ray_y[i] * z + ty
            pz = ray_z[i] * z + tz
            if not (px >= lx and px <= hx and py >= ly and py <= hy and pz >= lz and pz <= hz):
                continue
            num_cropped += 1
            cx = np.int64(np.floor(px * inverse_voxel))
            cy = np.int64(np.floor(py * inverse_voxel))
            cz = np.int64(np.floor(pz * inverse_voxel))
            if run < 0 or cx != rx or cy != ry or cz != rz:
                if run >= 0:  # flush the finished run
                    sums[run, 0], sums[run, 1], sums[run, 2] = s0, s1, s2
                    sums[run, 3], sums[run, 4], sums[run, 5] = s3, s4, s5
                    counts[run] = n
                above = upper[u]
                if above >= 0 and cells[above, 0] == cx and cells[above, 1] == cy and cells[above, 2] == cz:
                    run = above
                else:
                    run, is_new = _insert(table, cells, num_voxels, cx, cy, cz)
                    if is_new:
                        num_voxels += 1
                        counts[run] = 0
                        for column in range(6):
                            sums[run, column] = 0.0
                        if 2 * num_voxels > len(table):
                            table = _rehash(cells, num_voxels, 2 * len(table))
                rx, ry, rz = cx, cy, cz
                s0, s1, s2 = sums[run, 0], sums[run, 1], sums[run, 2]
                s3, s4, s5 = sums[run, 3], sums[run, 4], sums[run, 5]
                n = counts[run]
            upper[u] = run
            n += 1
            s0 += px
            s1 += py
            s2 += pz
            if has_rgb:
                s3 += np.float32(rgb[v, u, 0]) * rgb_scale
                s4 += np.float32(rgb[v, u, 1]) * rgb_scale
                s5 += np.float32(rgb[v, u, 2]) * rgb_scale
        if run >= 0:
            sums[run, 0], sums[run, 1], sums[run, 2] = s0, s1, s2
            sums[run, 3], sums[run, 4], sums[run, 5] = s3, s4, s5
            counts[run] = n
    # Same rounding as voxel_downsample: float64 sum -> float32, times the float64 1 / count -> float32.
    points = np.empty((num_voxels, 3), dtype=np.float32)
    colors = np.empty((num_voxels if has_rgb else 0, 3), dtype=np.float32)
    for voxel in range(num_voxels):
        inverse_count = 1.0 / counts[voxel]
        for column in range(3):
            points[voxel, column] = np.float32(np.float32(sums[voxel, column]) * inverse_count)
            if has_rgb:
                colors[voxel, column] = np.float32(np.float32(sums[voxel, 3 + column]) * inverse_count)
    return points, colors, num_valid, num_excluded, num_cropped, min_negative
