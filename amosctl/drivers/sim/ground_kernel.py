"""Compiled (numba) loops of :class:`amosctl.drivers.sim.ground.Ground`: the full element evaluation and the
per-body update between two of them.

Why compiled: a full evaluation is a few hundred elements, and as numpy it was ~100 small array calls
whose fixed cost (0.5-1 us each) made it 150-300 us, ten times the physics step; the same arithmetic as one
loop over the elements costs ~13 us (docs/simulator.md#speed-with-yielding-ground). The law is
the one of ground.py's numpy path (``Ground(..., compiled=False)``), which stays the readable reference:
``tests/sim/test_ground.py`` runs both on the same states and asks for agreement to floating-point noise.
Every formula below keeps that path's order of operations for the same reason.

This module imports numba, so it is imported only when a yielding ground is built (never for a rigid
world). The signatures are explicit: the kernels compile when this module is first imported and are cached
on disk (``cache=True``), so later runs load them in a fraction of a second and no call ever compiles.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from amosctl.drivers.sim.ground import _N_PER_CM3 as _RFT_SCALE
from amosctl.drivers.sim.ground import KIND_BEKKER, KIND_GRASS, KIND_RFT, RFT_GENERIC_N_PER_CM3

_C = RFT_GENERIC_N_PER_CM3
_A00, _A10 = _C["A00"], _C["A10"]
_BD, _BS, _B01 = _C["B11"] - _C["Bm11"], _C["B11"] + _C["Bm11"], _C["B01"]
_CS, _CD, _C01, _D10 = _C["C11"] + _C["Cm11"], _C["Cm11"] - _C["C11"], _C["C01"], _C["D10"]

# params: the ground's scalars, one float array (fewer arguments: each costs the call ~60 ns)
P_X0, P_Y0, P_INV_CELL, P_NX, P_NY = 0, 1, 2, 3, 4
P_HAS_RFT, P_HAS_BEKKER, P_GRASS_DRAG = 5, 6, 7
P_BEKKER_N, P_TAN_PHI, P_COHESION, P_RHO_G, P_N_PHI, P_PASSIVE_C = 8, 9, 10, 11, 12, 13
N_PARAMS = 14

_F8_1 = nb.float64[::1]
_F8_2 = nb.float64[:, ::1]
_I8_1 = nb.intp[::1]
_B1_1 = nb.boolean[::1]


@nb.njit(cache=True, inline="always")
def _rft(
    nx: float, ny: float, nz: float, hx: float, hy: float, mz: float, depth: float, area: float, zeta: float
) -> tuple[float, float, float]:
    """ground.rft_force for one element (same expressions, same order)."""
    hn = math.sqrt(hx * hx + hy * hy)
    if hn > 1e-9:
        ex, ey, en = hx, hy, hn
    else:
        ex, ey, en = nx, ny, math.sqrt(nx * nx + ny * ny)
    if en <= 1e-12:
        ex, ey = 1.0, ey * 1.0
    else:
        inv = 1.0 / en
        ex, ey = ex * inv, ey * inv
    ne = nx * ex + ny * ey
    npl2 = ne * ne + nz * nz
    inv2 = 1.0 / max(npl2, 1e-24)
    s2b = -2.0 * ne * nz * inv2
    c2b = (nz * nz - ne * ne) * inv2
    cg, sg = hn, -mz
    az = _A00 + _A10 * c2b + _BD * s2b * cg + _BS * c2b * sg + _B01 * sg
    ax = _CS * c2b * cg + _CD * s2b * sg
    ax = ax + _C01 * cg + _D10 * s2b
    scale = (zeta * _RFT_SCALE) * depth * area * math.sqrt(npl2)
    axs = ax * scale
    return -axs * ex, -axs * ey, az * scale


@nb.njit(cache=True, inline="always")
def _bekker(
    nx: float,
    ny: float,
    nz: float,
    mx: float,
    my: float,
    mz: float,
    depth: float,
    area: float,
    k_pa: float,
    params: np.ndarray,
) -> tuple[float, float, float]:
    """ground.bekker_force for one element (same expressions, same order)."""
    down = max(-nz, 0.0) * area
    p = k_pa * depth ** params[P_BEKKER_N]
    moving_down = mz < 0
    fz = p * down if moving_down else 0.0
    shear = (params[P_COHESION] + (p if moving_down else 0.0) * params[P_TAN_PHI]) * down
    passive = params[P_RHO_G] * depth * params[P_N_PHI] + params[P_PASSIVE_C]
    into = max(nx * mx + ny * my, 0.0)
    pa = passive * into * area
    return -(shear * mx) - pa * nx, -(shear * my) - pa * ny, fz


@nb.njit(
    nb.void(
        _F8_2, _F8_2, _F8_2, _F8_2, _F8_2, _F8_2, _I8_1, nb.intp, _I8_1,
        _F8_2, _F8_2, _F8_1, _F8_1, _F8_1, _F8_1, _I8_1, _F8_2, _F8_1,
        _F8_2, _B1_1, _F8_2, _F8_1, _F8_2, _F8_2, _F8_2, _F8_1, _F8_1, _F8_1, _F8_1, _F8_1,
    ),
    cache=True,
    nogil=True,
)  # fmt: skip
def evaluate(
    xpos: np.ndarray,
    xmat: np.ndarray,
    cvel: np.ndarray,
    xipos: np.ndarray,
    subtree_com: np.ndarray,
    xfrc: np.ndarray,
    bodies: np.ndarray,
    root: int,
    slot: np.ndarray,
    lpos: np.ndarray,
    lnormal: np.ndarray,
    area: np.ndarray,
    k: np.ndarray,
    c: np.ndarray,
    k_pa: np.ndarray,
    foot: np.ndarray,
    table: np.ndarray,
    params: np.ndarray,
    anchor: np.ndarray,
    inside: np.ndarray,
    force: np.ndarray,
    depth: np.ndarray,
    w0: np.ndarray,
    x0: np.ndarray,
    f0_dir: np.ndarray,
    f0_inv: np.ndarray,
    k_body: np.ndarray,
    c_body: np.ndarray,
    cap: np.ndarray,
    foot_force: np.ndarray,
) -> None:
    """One full evaluation of every element (ground.Ground._evaluate_numpy, element by element): writes
    ``xfrc`` for ``bodies`` and the state the per-body update and the next evaluation start from."""
    n = slot.shape[0]
    nbody = bodies.shape[0]
    x0f, y0f, inv_cell = params[P_X0], params[P_Y0], params[P_INV_CELL]
    ncx, ncy = int(params[P_NX]), int(params[P_NY])
    has_rft, has_bekker = params[P_HAS_RFT] != 0.0, params[P_HAS_BEKKER] != 0.0
    grass_drag = params[P_GRASS_DRAG]
    com = subtree_com[root]
    w0[:, :] = 0.0
    k_body[:] = 0.0
    c_body[:] = 0.0
    margin_body = np.zeros(nbody)
    damp_f = np.zeros((nbody, 3))
    damp_t = np.zeros((nbody, 3))
    foot_f = np.zeros((6, 3))
    # one pass: the numpy path's "no element in a granular medium" branch gives every element what the
    # general one gives a non-leading element (no force, not inside), so it needs no case of its own
    for i in range(n):
        j = slot[i]
        b = bodies[j]
        r = xmat[b]
        lx, ly, lz = lpos[i, 0], lpos[i, 1], lpos[i, 2]
        px = r[0] * lx + r[1] * ly + r[2] * lz + xpos[b, 0]
        py = r[3] * lx + r[4] * ly + r[5] * lz + xpos[b, 1]
        pz = r[6] * lx + r[7] * ly + r[8] * lz + xpos[b, 2]
        ox, oy, oz = lnormal[i, 0], lnormal[i, 1], lnormal[i, 2]
        nx = r[0] * ox + r[1] * oy + r[2] * oz
        ny = r[3] * ox + r[4] * oy + r[5] * oz
        nz = r[6] * ox + r[7] * oy + r[8] * oz
        ix = min(max(int((px - x0f) * inv_cell), 0), ncx - 1)
        iy = min(max(int((py - y0f) * inv_cell), 0), ncy - 1)
        cell = iy * ncx + ix
        kd = table[cell, 0]
        di = table[cell, 1] - pz
        depth[i] = di
        granular = di > 0 and kd in (KIND_RFT, KIND_BEKKER)
        grass = grass_drag != 0.0 and kd == KIND_GRASS and pz < table[cell, 3]
        fx = fy = fz = 0.0
        dx = dy = dz = 0.0
        lead = False
        if granular:
            if inside[i]:
                ux, uy, uz = px - anchor[i, 0], py - anchor[i, 1], pz - anchor[i, 2]
            else:
                ux = uy = uz = 0.0
            lead = ux * nx + uy * ny + uz * nz > -1e-12
        vn = 0.0
        if lead or grass:
            # velocity of a body point: v_lin + w x (x - c), c the subtree centre of mass cvel refers to
            wx, wy, wz = cvel[b, 0], cvel[b, 1], cvel[b, 2]
            ax, ay, az = px - com[0], py - com[1], pz - com[2]
            vx = cvel[b, 3] + (wy * az - wz * ay)
            vy = cvel[b, 4] + (wz * ax - wx * az)
            vz = cvel[b, 5] + (wx * ay - wy * ax)
            vn = vx * nx + vy * ny + vz * nz
        if lead:
            un = math.sqrt(ux * ux + uy * uy + uz * uz)
            if un > 1e-12:
                hx, hy, mz = ux / un, uy / un, uz / un
            else:
                hx, hy, mz = nx, ny, nz
            ai, zi = area[i], table[cell, 2]
            if has_bekker and (not has_rft or kd == KIND_BEKKER):
                yx, yy, yz = _bekker(nx, ny, nz, hx, hy, mz, di, ai, k_pa[i] * zi, params)
            else:
                yx, yy, yz = _rft(nx, ny, nz, hx, hy, mz, di, ai, zi)
            ymag = math.sqrt(yx * yx + yy * yy + yz * yz)
            tmag = k[i] * un
            if tmag > ymag:  # yielding: the model's force, the anchor follows (plastic flow)
                ratio = ymag / max(tmag, 1e-300)
                fx, fy, fz = yx, yy, yz
            else:  # elastic below the yield force
                ratio = 1.0
                kk = -k[i]
                fx, fy, fz = kk * ux, kk * uy, kk * uz
                margin_body[j] += max(ymag - tmag, 0.0)
            anchor[i, 0] = px - ux * ratio
            anchor[i, 1] = py - uy * ratio
            anchor[i, 2] = pz - uz * ratio
            k_body[j] += k[i]
            c_body[j] += c[i]
            if vn > 0:
                cv = c[i] * vn
                dx, dy, dz = cv * nx, cv * ny, cv * nz
        inside[i] = lead
        if grass and vn > 0:
            s = grass_drag * area[i] * vn
            fx, fy, fz = fx - s * nx, fy - s * ny, fz - s * nz
        force[i, 0], force[i, 1], force[i, 2] = fx, fy, fz
        rx, ry, rz = px - xipos[b, 0], py - xipos[b, 1], pz - xipos[b, 2]
        w0[j, 0] += fx
        w0[j, 1] += fy
        w0[j, 2] += fz
        w0[j, 3] += ry * fz - rz * fy
        w0[j, 4] += rz * fx - rx * fz
        w0[j, 5] += rx * fy - ry * fx
        damp_f[j, 0] += dx
        damp_f[j, 1] += dy
        damp_f[j, 2] += dz
        damp_t[j, 0] += ry * dz - rz * dy
        damp_t[j, 1] += rz * dx - rx * dz
        damp_t[j, 2] += rx * dy - ry * dx
        leg = foot[i]
        if leg >= 0:
            foot_f[leg, 0] += fx - dx
            foot_f[leg, 1] += fy - dy
            foot_f[leg, 2] += fz - dz
    for j in range(nbody):
        b = bodies[j]
        for a in range(3):
            xfrc[b, a] = w0[j, a] - damp_f[j, a]
            xfrc[b, 3 + a] = w0[j, 3 + a] - damp_t[j, a]
            x0[j, a] = xipos[b, a]
        fmag = math.sqrt(w0[j, 0] * w0[j, 0] + w0[j, 1] * w0[j, 1] + w0[j, 2] * w0[j, 2])
        f0_inv[j] = 1.0 / max(fmag, 1e-9)
        for a in range(3):
            f0_dir[j, a] = w0[j, a] * f0_inv[j]
        # elastic loading is allowed up to the yield force of the body's elements, not beyond
        cap[j] = fmag + margin_body[j]
    for leg in range(6):
        foot_force[leg] = math.sqrt(foot_f[leg, 0] ** 2 + foot_f[leg, 1] ** 2 + foot_f[leg, 2] ** 2)


@nb.njit(
    nb.void(
        _F8_2, _F8_2, _F8_2, _F8_2, _I8_1, nb.intp,
        _F8_2, _F8_2, _F8_2, _F8_1, _F8_1, _F8_1, _F8_1,
    ),
    cache=True,
    nogil=True,
)  # fmt: skip
def unload(
    xipos: np.ndarray,
    cvel: np.ndarray,
    subtree_com: np.ndarray,
    xfrc: np.ndarray,
    bodies: np.ndarray,
    root: int,
    w0: np.ndarray,
    x0: np.ndarray,
    f0_dir: np.ndarray,
    f0_inv: np.ndarray,
    k_body: np.ndarray,
    c_body: np.ndarray,
    cap: np.ndarray,
) -> None:
    """The per-body update between full evaluations (ground.Ground._unload_numpy): elastic in every
    direction from the last evaluation's force, capped at the elements' yield forces, never pulling, with
    the loaded elements' damping along the held force; writes ``xfrc`` for ``bodies``."""
    com = subtree_com[root]
    for j in range(bodies.shape[0]):
        b = bodies[j]
        kb = k_body[j]
        fx = w0[j, 0] - kb * (xipos[b, 0] - x0[j, 0])
        fy = w0[j, 1] - kb * (xipos[b, 1] - x0[j, 1])
        fz = w0[j, 2] - kb * (xipos[b, 2] - x0[j, 2])
        mag = math.sqrt(fx * fx + fy * fy + fz * fz)
        push = fx * w0[j, 0] + fy * w0[j, 1] + fz * w0[j, 2] > 0
        scale = min(1.0, cap[j] / max(mag, 1e-12)) if push else 0.0
        held = min(scale * mag * f0_inv[j], 1.0)
        # the loaded elements' damping, on the body's centre-of-mass velocity along the held force
        ax, ay, az = xipos[b, 0] - com[0], xipos[b, 1] - com[1], xipos[b, 2] - com[2]
        wx, wy, wz = cvel[b, 0], cvel[b, 1], cvel[b, 2]
        vx = cvel[b, 3] + (wy * az - wz * ay)
        vy = cvel[b, 4] + (wz * ax - wx * az)
        vz = cvel[b, 5] + (wx * ay - wy * ax)
        dx, dy, dz = f0_dir[j, 0], f0_dir[j, 1], f0_dir[j, 2]
        damp = c_body[j] * (vx * dx + vy * dy + vz * dz) if scale > 0 else 0.0
        xfrc[b, 0] = fx * scale - damp * dx
        xfrc[b, 1] = fy * scale - damp * dy
        xfrc[b, 2] = fz * scale - damp * dz
        xfrc[b, 3] = w0[j, 3] * held
        xfrc[b, 4] = w0[j, 4] * held
        xfrc[b, 5] = w0[j, 5] * held
