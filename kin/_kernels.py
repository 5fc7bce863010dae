"""Compiled kernels: the DH chain, written once.

Every kinematic quantity in :mod:`kin` (poses, link frames, Jacobians, Monte Carlo samples) goes
through :func:`chain`, which multiplies the link transforms of one robot table (possibly perturbed
per pose) for a batch of joint vectors. It is compiled by numba twice from the same source: a serial
version for small batches (no thread start-up cost) and a parallel one over poses.

Inputs are flat: ``params (Np, n, 4)`` and the cosines/sines of alpha ``(Np, n)`` with ``Np`` either
1 (one table for every pose) or ``N``; joint values ``q (Nq, n)`` with ``Nq`` either 1 or ``N``.
"""

from __future__ import annotations

import numba
import numpy as np

PARALLEL_MIN = 4096
"""Batches at least this large use the multi-threaded kernel."""


def _chain(params, ca, sa, q, revolute, modified, base, tool, n_out, out, frames):
    """Write ``base @ A_1 ... A_n @ tool`` of pose ``i`` to ``out[i]`` (3x4 used, last row set).

    When ``frames`` is True, ``out`` has shape ``(N, n + 2, 4, 4)`` and receives the base, every link
    frame 1..n and the tool frame; otherwise ``out`` is ``(N, 1, 4, 4)`` with the tool frame only.
    """
    n = revolute.shape[0]
    n_p = params.shape[0]
    n_q = q.shape[0]
    for i in numba.prange(n_out):
        ip = i if n_p > 1 else 0
        iq = i if n_q > 1 else 0
        r00 = base[0, 0]; r01 = base[0, 1]; r02 = base[0, 2]; px = base[0, 3]  # noqa: E702
        r10 = base[1, 0]; r11 = base[1, 1]; r12 = base[1, 2]; py = base[1, 3]  # noqa: E702
        r20 = base[2, 0]; r21 = base[2, 1]; r22 = base[2, 2]; pz = base[2, 3]  # noqa: E702
        if frames:
            for r in range(4):
                for c in range(4):
                    out[i, 0, r, c] = base[r, c]
        for j in range(n):
            th = params[ip, j, 2]
            dd = params[ip, j, 3]
            if revolute[j]:
                th += q[iq, j]
            else:
                dd += q[iq, j]
            aa = params[ip, j, 1]
            c_a = ca[ip, j]
            s_a = sa[ip, j]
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
            n00 = r00 * a00 + r01 * a10 + r02 * a20
            n01 = r00 * a01 + r01 * a11 + r02 * a21
            n02 = r00 * a02 + r01 * a12 + r02 * a22
            n10 = r10 * a00 + r11 * a10 + r12 * a20
            n11 = r10 * a01 + r11 * a11 + r12 * a21
            n12 = r10 * a02 + r11 * a12 + r12 * a22
            n20 = r20 * a00 + r21 * a10 + r22 * a20
            n21 = r20 * a01 + r21 * a11 + r22 * a21
            n22 = r20 * a02 + r21 * a12 + r22 * a22
            px += r00 * a03 + r01 * a13 + r02 * a23
            py += r10 * a03 + r11 * a13 + r12 * a23
            pz += r20 * a03 + r21 * a13 + r22 * a23
            r00 = n00; r01 = n01; r02 = n02  # noqa: E702
            r10 = n10; r11 = n11; r12 = n12  # noqa: E702
            r20 = n20; r21 = n21; r22 = n22  # noqa: E702
            if frames:
                f = out[i, j + 1]
                f[0, 0] = r00; f[0, 1] = r01; f[0, 2] = r02; f[0, 3] = px  # noqa: E702
                f[1, 0] = r10; f[1, 1] = r11; f[1, 2] = r12; f[1, 3] = py  # noqa: E702
                f[2, 0] = r20; f[2, 1] = r21; f[2, 2] = r22; f[2, 3] = pz  # noqa: E702
                f[3, 0] = 0.0; f[3, 1] = 0.0; f[3, 2] = 0.0; f[3, 3] = 1.0  # noqa: E702
        g = out[i, out.shape[1] - 1]
        for r in range(3):
            if r == 0:
                b0 = r00; b1 = r01; b2 = r02; bp = px  # noqa: E702
            elif r == 1:
                b0 = r10; b1 = r11; b2 = r12; bp = py  # noqa: E702
            else:
                b0 = r20; b1 = r21; b2 = r22; bp = pz  # noqa: E702
            for c in range(3):
                g[r, c] = b0 * tool[0, c] + b1 * tool[1, c] + b2 * tool[2, c]
            g[r, 3] = bp + b0 * tool[0, 3] + b1 * tool[1, 3] + b2 * tool[2, 3]
        g[3, 0] = 0.0
        g[3, 1] = 0.0
        g[3, 2] = 0.0
        g[3, 3] = 1.0


_serial = numba.njit(cache=True, fastmath=False)(_chain)
_parallel = numba.njit(cache=True, parallel=True, fastmath=False)(_chain)


def chain(params, ca, sa, q, revolute, modified, base, tool, n_out, frames):
    """Run the chain kernel; returns ``(n_out, 4, 4)`` or ``(n_out, n + 2, 4, 4)`` when ``frames``."""
    n = revolute.shape[0]
    out = np.empty((n_out, n + 2 if frames else 1, 4, 4))
    kernel = _parallel if n_out >= PARALLEL_MIN else _serial
    kernel(params, ca, sa, q, revolute, modified, base, tool, n_out, out, frames)
    return out if frames else out[:, 0]
