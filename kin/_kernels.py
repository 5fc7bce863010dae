"""Compiled kernels: the DH chain, written once.

Every kinematic quantity in :mod:`kin` (poses, link frames, Jacobians, Monte Carlo samples) goes
through :func:`chain`, which multiplies the link transforms of one robot table (possibly perturbed
per pose) for a batch of joint vectors. It is compiled by numba twice from the same source: a serial
version for small batches (no thread start-up cost) and a parallel one over poses.

Inputs are flat: ``params (Np, n, 4)`` with ``Np`` either 1 (one table for every pose) or ``N``,
the cosines/sines of the first table's alpha ``(1, n)`` (used when ``Np == 1``; a per-pose table
has its alpha trigonometry done in the kernel), and joint values ``q (Nq, n)`` with ``Nq`` either
1 or ``N``.
"""

from __future__ import annotations

import numba
import numpy as np

PARALLEL_MIN = 2048
"""Batches at least this large use the multi-threaded kernel."""


BLOCK = 256
"""Poses per block: the inner loops run over the poses of a block, so they vectorise."""


def _chain(params, ca, sa, q, revolute, modified, base, tool, n_out, out, frames):
    """Write ``base @ A_1 ... A_n @ tool`` of pose ``i`` to ``out[i, -1]``.

    When ``frames`` is True, ``out`` has shape ``(N, n + 2, 4, 4)`` and receives the base, every link
    frame 1..n and the tool frame; otherwise ``out`` is ``(N, 1, 4, 4)`` with the tool frame only.
    The accumulated 3x4 pose of each pose of a block lives in the rows of ``acc`` (r00 r01 r02 px
    r10 ... pz), so the per-link update is one branch-free loop over the block.
    """
    n = revolute.shape[0]
    n_p = params.shape[0]
    n_q = q.shape[0]
    last = out.shape[1] - 1
    for b in numba.prange((n_out + BLOCK - 1) // BLOCK):
        s = b * BLOCK
        m = min(n_out, s + BLOCK) - s
        acc = np.empty((12, BLOCK))
        cab = np.empty(BLOCK)
        sab = np.empty(BLOCK)
        for k in range(m):
            for r in range(3):
                for c in range(4):
                    acc[4 * r + c, k] = base[r, c]
            if frames:
                for r in range(4):
                    for c in range(4):
                        out[s + k, 0, r, c] = base[r, c]
        for j in range(n):
            rev = revolute[j]
            # alpha's cosine/sine for the block, in its own loop so the main one stays branch-free
            if n_p > 1:  # a perturbed table per pose
                for k in range(m):
                    cab[k] = np.cos(params[s + k, j, 0])
                    sab[k] = np.sin(params[s + k, j, 0])
            else:
                for k in range(m):
                    cab[k] = ca[0, j]
                    sab[k] = sa[0, j]
            for k in range(m):
                i = s + k
                ip = i if n_p > 1 else 0
                iq = i if n_q > 1 else 0
                th = params[ip, j, 2]
                dd = params[ip, j, 3]
                if rev:
                    th += q[iq, j]
                else:
                    dd += q[iq, j]
                aa = params[ip, j, 1]
                c_a = cab[k]
                s_a = sab[k]
                ct = np.cos(th)
                st = np.sin(th)
                if modified:  # Rx(alpha) Tx(a) Rz(theta) Tz(d)
                    a00 = ct; a01 = -st; a02 = 0.0; a03 = aa  # noqa: E702
                    a10 = st * c_a; a11 = ct * c_a; a12 = -s_a; a13 = -dd * s_a  # noqa: E702
                    a20 = st * s_a; a21 = ct * s_a; a22 = c_a; a23 = dd * c_a  # noqa: E702
                else:  # Rz(theta) Tz(d) Tx(a) Rx(alpha)
                    a00 = ct; a01 = -st * c_a; a02 = st * s_a; a03 = aa * ct  # noqa: E702
                    a10 = st; a11 = ct * c_a; a12 = -ct * s_a; a13 = aa * st  # noqa: E702
                    a20 = 0.0; a21 = s_a; a22 = c_a; a23 = dd  # noqa: E702
                for r in range(3):
                    b0 = acc[4 * r, k]
                    b1 = acc[4 * r + 1, k]
                    b2 = acc[4 * r + 2, k]
                    acc[4 * r, k] = b0 * a00 + b1 * a10 + b2 * a20
                    acc[4 * r + 1, k] = b0 * a01 + b1 * a11 + b2 * a21
                    acc[4 * r + 2, k] = b0 * a02 + b1 * a12 + b2 * a22
                    acc[4 * r + 3, k] += b0 * a03 + b1 * a13 + b2 * a23
            if frames:
                for k in range(m):
                    f = out[s + k, j + 1]
                    for r in range(3):
                        for c in range(4):
                            f[r, c] = acc[4 * r + c, k]
                    f[3, 0] = 0.0
                    f[3, 1] = 0.0
                    f[3, 2] = 0.0
                    f[3, 3] = 1.0
        for k in range(m):
            g = out[s + k, last]
            for r in range(3):
                b0 = acc[4 * r, k]
                b1 = acc[4 * r + 1, k]
                b2 = acc[4 * r + 2, k]
                for c in range(3):
                    g[r, c] = b0 * tool[0, c] + b1 * tool[1, c] + b2 * tool[2, c]
                g[r, 3] = acc[4 * r + 3, k] + b0 * tool[0, 3] + b1 * tool[1, 3] + b2 * tool[2, 3]
            g[3, 0] = 0.0
            g[3, 1] = 0.0
            g[3, 2] = 0.0
            g[3, 3] = 1.0


# 'nsz' and 'arcp' change no result here (there is no division and no signed-zero test; checked
# bit-identical against the strict build) but setting any fastmath flag lets LLVM vectorise the
# block loops, about 2x faster. Flags that assume finite inputs ('nnan', 'ninf') are not used.
_FLAGS = {"nsz", "arcp"}
_serial = numba.njit(cache=True, fastmath=_FLAGS)(_chain)
_parallel = numba.njit(cache=True, parallel=True, fastmath=_FLAGS)(_chain)


def chain(params, ca, sa, q, revolute, modified, base, tool, n_out, frames):
    """Run the chain kernel; returns ``(n_out, 4, 4)`` or ``(n_out, n + 2, 4, 4)`` when ``frames``."""
    n = revolute.shape[0]
    out = np.empty((n_out, n + 2 if frames else 1, 4, 4))
    kernel = _parallel if n_out >= PARALLEL_MIN else _serial
    kernel(params, ca, sa, q, revolute, modified, base, tool, n_out, out, frames)
    return out if frames else out[:, 0]


def _twists(F, modified, out):
    """Parameter Jacobian from the raw frames ``F (N, n + 2, 4, 4)`` into ``out (N, 6, n, 4)``.

    For link i the four parameters move the tool point p by unit twists: standard DH — theta about
    z_{i-1} through o_{i-1}, d along z_{i-1}, a along x_i, alpha about x_i through o_i; modified DH —
    alpha about x_{i-1} through o_{i-1}, a along x_{i-1}, theta about z_i through o_i, d along z_i.
    A rotation about unit axis u through o gives (u x (p - o), u); a translation (u, 0).
    """
    N = F.shape[0]
    n = F.shape[1] - 2
    for i in numba.prange(N):
        px = F[i, n + 1, 0, 3]
        py = F[i, n + 1, 1, 3]
        pz = F[i, n + 1, 2, 3]
        for j in range(n):
            fx = j if modified else j + 1  # frame holding the alpha/a axis (x)
            fz = j + 1 if modified else j  # frame holding the theta/d axis (z)
            for col, fr, ax in ((0, fx, 0), (2, fz, 2)):
                ux = F[i, fr, 0, ax]
                uy = F[i, fr, 1, ax]
                uz = F[i, fr, 2, ax]
                rx = px - F[i, fr, 0, 3]
                ry = py - F[i, fr, 1, 3]
                rz = pz - F[i, fr, 2, 3]
                out[i, 0, j, col] = uy * rz - uz * ry
                out[i, 1, j, col] = uz * rx - ux * rz
                out[i, 2, j, col] = ux * ry - uy * rx
                out[i, 3, j, col] = ux
                out[i, 4, j, col] = uy
                out[i, 5, j, col] = uz
                out[i, 0, j, col + 1] = ux
                out[i, 1, j, col + 1] = uy
                out[i, 2, j, col + 1] = uz
                out[i, 3, j, col + 1] = 0.0
                out[i, 4, j, col + 1] = 0.0
                out[i, 5, j, col + 1] = 0.0


_twists_serial = numba.njit(cache=True, fastmath=_FLAGS)(_twists)
_twists_parallel = numba.njit(cache=True, parallel=True, fastmath=_FLAGS)(_twists)


def twists(F, modified, out):
    """Run the parameter-Jacobian kernel on raw frames into ``out (N, 6, n, 4)`` (C-contiguous)."""
    kernel = _twists_parallel if F.shape[0] >= PARALLEL_MIN else _twists_serial
    kernel(F, modified, out)
