"""numba kernels of ``RobotFilter.robot_mask``: cull grid; exact primitive tests in one pass over the points.

Plain Python until ``compiled()`` (called by ``RobotFilter.robot_mask``) imports numba and jit-compiles them,
so importing this module does not import numba; compiled code is cached on disk (``cache=True``). The
primitive tests repeat the float32 arithmetic of the NumPy signed distances they replace, operation by
operation (no fastmath, so no fused multiply-adds).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np

SPHERE, BOX, CYLINDER, CAPSULE, MESH = 0, 1, 2, 3, 4  # shape kind codes
KIND_CODE = {"sphere": SPHERE, "box": BOX, "cylinder": CYLINDER, "capsule": CAPSULE, "mesh": MESH}


def _primitive_sdf(kind: int, x: float, y: float, z: float, a: float, b: float, c: float) -> float:
    """Signed distance of a centred primitive (axis z) of size (a, b, c) (float32: exact; float64: cull)."""
    zero = np.float32(0.0)
    if kind == SPHERE:
        return np.float32(math.sqrt(x * x + y * y + z * z)) - a
    if kind == BOX:
        qx, qy, qz = abs(x) - a, abs(y) - b, abs(z) - c
        ox, oy, oz = max(qx, zero), max(qy, zero), max(qz, zero)
        return np.float32(math.sqrt(ox * ox + oy * oy + oz * oz)) + min(max(qx, qy, qz), zero)
    if kind == CYLINDER:
        radial = np.float32(math.sqrt(x * x + y * y)) - a
        axial = abs(z) - b
        o_radial, o_axial = max(radial, zero), max(axial, zero)
        outside = np.float32(math.sqrt(o_radial * o_radial + o_axial * o_axial))
        return outside + min(max(radial, axial), zero)
    axial = z - min(max(z, -b), b)  # capsule
    return np.float32(math.sqrt(x * x + y * y + axial * axial)) - a


def cull_bits(
    R_base_shape: np.ndarray,
    t_base_shape: np.ndarray,
    cull_kind: np.ndarray,
    cull_size: np.ndarray,
    tolerance: np.ndarray,
    shape_bit: np.ndarray,
    first: np.ndarray,
    extent: np.ndarray,
    lo: np.ndarray,
    cell_size: float,
    cells: np.ndarray,
) -> np.ndarray:
    """(prod(cells),) uint64: bit b of a cell is set if a shape of bit b may come within the margin of it.

    Each cell of a shape's base-frame box (``first``, ``extent`` (S, 3) cell indices) is marked when a lower
    bound of the shape's distance at the cell centre (float64) is at most ``tolerance`` (S,).
    """
    bits = np.zeros(cells[0] * cells[1] * cells[2], dtype=np.uint64)
    for s in range(len(first)):
        bit = np.uint64(1) << np.uint64(shape_bit[s])
        a, b, c = cull_size[s, 0], cull_size[s, 1], cull_size[s, 2]
        for i in range(first[s, 0], first[s, 0] + extent[s, 0]):
            dx = lo[0] + (i + 0.5) * cell_size - t_base_shape[s, 0]
            for j in range(first[s, 1], first[s, 1] + extent[s, 1]):
                dy = lo[1] + (j + 0.5) * cell_size - t_base_shape[s, 1]
                for k in range(first[s, 2], first[s, 2] + extent[s, 2]):
                    dz = lo[2] + (k + 0.5) * cell_size - t_base_shape[s, 2]
                    x = R_base_shape[s, 0, 0] * dx + R_base_shape[s, 1, 0] * dy + R_base_shape[s, 2, 0] * dz
                    y = R_base_shape[s, 0, 1] * dx + R_base_shape[s, 1, 1] * dy + R_base_shape[s, 2, 1] * dz
                    z = R_base_shape[s, 0, 2] * dx + R_base_shape[s, 1, 2] * dy + R_base_shape[s, 2, 2] * dz
                    if _primitive_sdf(cull_kind[s], x, y, z, a, b, c) <= tolerance[s]:
                        bits[(i * cells[1] + j) * cells[2] + k] |= bit
    return bits


def primitive_mask(
    points: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    inverse_cell: np.float32,
    cells: np.ndarray,
    bits: np.ndarray,
    bit_start: np.ndarray,
    bit_shapes: np.ndarray,
    R_base_shape: np.ndarray,
    t_base_shape: np.ndarray,
    kind: np.ndarray,
    size: np.ndarray,
    margin: np.float32,
    mesh_bits: np.uint64,
) -> tuple[np.ndarray, np.ndarray]:
    """Exact primitive test of every point of the box [lo, hi] against the shapes its cull cell lists.

    Args:
        points: (N, 3) float32 base-frame points.
        bit_start, bit_shapes: CSR list of the shapes of each cull bit.
        R_base_shape, t_base_shape, size: (S, 3, 3), (S, 3), (S, 3) float32 poses and sizes.
        mesh_bits: the cull bits that hold a mesh shape.

    Returns:
        (N,) bool, True where a primitive is within ``margin``, and (N,) uint64 cull bits left for the mesh
        test (0 where the point is already a robot point).
    """
    n = len(points)
    mask = np.zeros(n, dtype=np.bool_)
    pending = np.zeros(n, dtype=np.uint64)
    for p in range(n):
        px, py, pz = points[p, 0], points[p, 1], points[p, 2]
        if not (lo[0] <= px <= hi[0] and lo[1] <= py <= hi[1] and lo[2] <= pz <= hi[2]):
            continue
        i = min(int((px - lo[0]) * inverse_cell), cells[0] - 1)
        j = min(int((py - lo[1]) * inverse_cell), cells[1] - 1)
        k = min(int((pz - lo[2]) * inverse_cell), cells[2] - 1)
        cell_bits = bits[(i * cells[1] + j) * cells[2] + k]
        remaining, bit = cell_bits, 0
        while remaining and not mask[p]:
            if remaining & np.uint64(1):
                for index in range(bit_start[bit], bit_start[bit + 1]):
                    s = bit_shapes[index]
                    if kind[s] == MESH:
                        continue
                    dx, dy, dz = px - t_base_shape[s, 0], py - t_base_shape[s, 1], pz - t_base_shape[s, 2]
                    x = R_base_shape[s, 0, 0] * dx + R_base_shape[s, 1, 0] * dy + R_base_shape[s, 2, 0] * dz
                    y = R_base_shape[s, 0, 1] * dx + R_base_shape[s, 1, 1] * dy + R_base_shape[s, 2, 1] * dz
                    z = R_base_shape[s, 0, 2] * dx + R_base_shape[s, 1, 2] * dy + R_base_shape[s, 2, 2] * dz
                    if _primitive_sdf(kind[s], x, y, z, size[s, 0], size[s, 1], size[s, 2]) <= margin:
                        mask[p] = True
                        break
            remaining >>= np.uint64(1)
            bit += 1
        if not mask[p]:
            pending[p] = cell_bits & mesh_bits
    return mask, pending


@functools.cache
def compiled() -> tuple[Callable[..., np.ndarray], Callable[..., tuple[np.ndarray, np.ndarray]]]:
    """The jit-compiled ``(cull_bits, primitive_mask)`` (imports numba on the first call)."""
    import numba

    jit = numba.njit(cache=True, nogil=True)
    global _primitive_sdf  # the kernels call the compiled distance: rebind it before they are compiled
    _primitive_sdf = jit(_primitive_sdf)
    return jit(cull_bits), jit(primitive_mask)
