"""Compiled kernels: the DH chain, written once.

Every kinematic quantity in :mod:`kin` (poses, link frames, Jacobians, Monte Carlo samples) goes
through :func:`chain`, which multiplies the link transforms of one robot table (possibly perturbed
per pose) for a batch of joint vectors. It is compiled by numba twice from the same source: a serial
version for small batches (no thread start-up cost) and a parallel one over poses.

Inputs are flat: the nominal table ``params (1, n, 4)`` with the cosines/sines of its alpha, the
deviations ``delta (Nd, n, 4)`` added to it in the kernel (``Nd`` either 1 — then ``chain`` folds
them into the table and passes zeros — or ``N``, a perturbed table per pose whose alpha trigonometry
is done in the kernel), and joint values ``q (Nq, n)`` with ``Nq`` either 1 or ``N``. A perturbed
batch never materialises ``params + delta``.
"""

from __future__ import annotations

import types

import numba
import numpy as np

PARALLEL_MIN = 2048
"""Batches at least this large use the multi-threaded kernel."""


BLOCK = 256
"""Poses per block: the inner loops run over the poses of a block, so they vectorise."""


# -- sine and cosine of a block, vectorised ---------------------------------------------------------
#
# The library's sin/cos (a ``sincos`` call per angle) do not vectorise and were ~2/3 of the chain's
# time (~19 ns a pair against ~3 ns here). Below: the classic fdlibm scheme, written so LLVM can
# vectorise it. Reduction by the nearest multiple of pi/2 with pi/2 split in three 33-bit parts
# (exact products for |n| < 2^20), then fdlibm's minimax polynomials on [-pi/4, pi/4] and the
# quadrant's swap and signs as selects. Within 1 ulp of libm's result in absolute terms (at most
# 1.2e-16 from it, checked in tests/test_kinematics.py); angles beyond ±1e5 rad go to libm.

_PIO2_1 = 1.57079632673412561417e00  # first 33 bits of pi/2
_PIO2_2 = 6.07710050630396597660e-11  # next 33 bits
_PIO2_3 = 2.02226624871116645580e-21  # next 33 bits
_INV_PIO2 = 6.36619772367581382433e-01
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
SINCOS_LIMIT = 1e5
"""Angles up to this magnitude [rad] take the vectorised path; larger ones (and inf/NaN) libm's."""


def _sincos(x, co, so, m):
    """``co[k], so[k] = cos(x[k]), sin(x[k])`` for ``k < m``."""
    n_big = 0
    for k in range(m):
        v = x[k]
        n_big += not abs(v) <= SINCOS_LIMIT
        n = np.rint(v * _INV_PIO2)
        r = ((v - n * _PIO2_1) - n * _PIO2_2) - n * _PIO2_3
        z = r * r
        w = z * z
        ps = _S2 + z * (_S3 + z * _S4) + z * w * (_S5 + z * _S6)
        s = r + z * r * (_S1 + z * ps)
        pc = z * (_C1 + z * (_C2 + z * _C3)) + w * w * (_C4 + z * (_C5 + z * _C6))
        hz = 0.5 * z
        w1 = 1.0 - hz
        c = w1 + (((1.0 - w1) - hz) + z * pc)
        quadrant = n - 4.0 * np.floor(n * 0.25)  # 0, 1, 2, 3
        odd = quadrant == 1.0 or quadrant == 3.0
        sv = c if odd else s
        cv = s if odd else c
        so[k] = -sv if quadrant >= 2.0 else sv
        co[k] = -cv if (quadrant == 1.0 or quadrant == 2.0) else cv
    if n_big:
        for k in range(m):
            if not abs(x[k]) <= SINCOS_LIMIT:
                co[k] = np.cos(x[k])
                so[k] = np.sin(x[k])


def _chain(params, delta, ca, sa, q, revolute, modified, base, tool, base_eye, tool_eye, n_out, out, frames):
    """Write ``base @ A_1 ... A_n @ tool`` of pose ``i`` to ``out[i, -1]``.

    When ``frames`` is True, ``out`` has shape ``(N, n + 2, 4, 4)`` and receives the base, every link
    frame 1..n and the tool frame; otherwise ``out`` is ``(N, 1, 4, 4)`` with the tool frame only.

    Per block of poses and per link, one loop gathers the link's values into short contiguous arrays,
    :func:`_sincos` (vectorised) does their trigonometry, and one branch-free loop per case applies
    the link to the accumulated 3x4 poses in the rows of ``acc`` (r00 r01 r02 px r10 ... pz), so
    that it vectorises too. The link is applied in factored form, an elementary rotation at a
    time: standard DH ``Rz(theta) Tz(d) Tx(a) Rx(alpha)``, modified ``Rx(alpha) Tx(a) Rz(theta) Tz(d)``
    (10 multiplications a row instead of 12 for the full 3x4 product). An identity ``base``
    (``base_eye``) starts the chain at the first link, an identity ``tool`` (``tool_eye``) is copied.
    """
    n = revolute.shape[0]
    n_d = delta.shape[0]
    n_q = q.shape[0]
    last = out.shape[1] - 1
    for b in numba.prange((n_out + BLOCK - 1) // BLOCK):
        s = b * BLOCK
        m = min(n_out, s + BLOCK) - s
        acc = np.empty((12, BLOCK))
        w = np.empty((8, BLOCK))  # theta, cos theta, sin theta, alpha, cos alpha, sin alpha, a, d of one link
        for r in range(3):
            for c in range(4):
                v = base[r, c]
                for k in range(m):
                    acc[4 * r + c, k] = v
        if frames:
            for k in range(m):
                for r in range(4):
                    for c in range(4):
                        out[s + k, 0, r, c] = base[r, c]
        for j in range(n):
            rev = revolute[j]
            a0 = params[0, j, 1]
            t0 = params[0, j, 2]
            d0 = params[0, j, 3]
            for k in range(m):
                i = s + k
                idl = i if n_d > 1 else 0
                iq = i if n_q > 1 else 0
                th = t0 + delta[idl, j, 2]
                dd = d0 + delta[idl, j, 3]
                if rev:
                    th += q[iq, j]
                else:
                    dd += q[iq, j]
                w[0, k] = th
                w[6, k] = a0 + delta[idl, j, 1]
                w[7, k] = dd
            _sincos_nb(w[0], w[1], w[2], m)
            if n_d > 1:  # a perturbed table per pose: its alpha's trigonometry too
                al = params[0, j, 0]
                for k in range(m):
                    w[3, k] = al + delta[s + k, j, 0]
                _sincos_nb(w[3], w[4], w[5], m)
            else:
                for k in range(m):
                    w[4, k] = ca[0, j]
                    w[5, k] = sa[0, j]
            # the link update, one branch-free loop per case so that each vectorises
            if j == 0 and base_eye:  # the first link transform itself
                if modified:  # Rx(alpha) Tx(a) Rz(theta) Tz(d)
                    for k in range(m):
                        ct = w[1, k]; st = w[2, k]; c_a = w[4, k]; s_a = w[5, k]; dd = w[7, k]  # noqa: E702
                        acc[0, k] = ct; acc[1, k] = -st; acc[2, k] = 0.0; acc[3, k] = w[6, k]  # noqa: E702
                        acc[4, k] = st * c_a; acc[5, k] = ct * c_a; acc[6, k] = -s_a; acc[7, k] = -dd * s_a  # noqa: E702
                        acc[8, k] = st * s_a; acc[9, k] = ct * s_a; acc[10, k] = c_a; acc[11, k] = dd * c_a  # noqa: E702
                else:  # Rz(theta) Tz(d) Tx(a) Rx(alpha)
                    for k in range(m):
                        ct = w[1, k]; st = w[2, k]; c_a = w[4, k]; s_a = w[5, k]; aa = w[6, k]  # noqa: E702
                        acc[0, k] = ct; acc[1, k] = -st * c_a; acc[2, k] = st * s_a; acc[3, k] = aa * ct  # noqa: E702
                        acc[4, k] = st; acc[5, k] = ct * c_a; acc[6, k] = -ct * s_a; acc[7, k] = aa * st  # noqa: E702
                        acc[8, k] = 0.0; acc[9, k] = s_a; acc[10, k] = c_a; acc[11, k] = w[7, k]  # noqa: E702
            elif modified:  # Rx(alpha), Tx(a), then Rz(theta), Tz(d)
                for k in range(m):
                    ct = w[1, k]; st = w[2, k]; c_a = w[4, k]; s_a = w[5, k]; aa = w[6, k]; dd = w[7, k]  # noqa: E702
                    for r in range(3):
                        b0 = acc[4 * r, k]
                        b1 = acc[4 * r + 1, k]
                        b2 = acc[4 * r + 2, k]
                        y = b1 * c_a + b2 * s_a
                        z = b2 * c_a - b1 * s_a
                        acc[4 * r, k] = b0 * ct + y * st
                        acc[4 * r + 1, k] = y * ct - b0 * st
                        acc[4 * r + 2, k] = z
                        acc[4 * r + 3, k] += aa * b0 + dd * z
            else:  # Rz(theta), Tz(d), Tx(a), then Rx(alpha)
                for k in range(m):
                    ct = w[1, k]; st = w[2, k]; c_a = w[4, k]; s_a = w[5, k]; aa = w[6, k]; dd = w[7, k]  # noqa: E702
                    for r in range(3):
                        b0 = acc[4 * r, k]
                        b1 = acc[4 * r + 1, k]
                        b2 = acc[4 * r + 2, k]
                        x = b0 * ct + b1 * st
                        y = b1 * ct - b0 * st
                        acc[4 * r, k] = x
                        acc[4 * r + 1, k] = y * c_a + b2 * s_a
                        acc[4 * r + 2, k] = b2 * c_a - y * s_a
                        acc[4 * r + 3, k] += dd * b2 + aa * x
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
            if tool_eye:
                for r in range(3):
                    for c in range(4):
                        g[r, c] = acc[4 * r + c, k]
            else:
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


# 'nsz' and 'arcp' change no result of the chain (it has no division and no signed-zero test) but
# setting any fastmath flag lets LLVM vectorise the block loops, about 2x faster. The kernels below
# that divide (pose error, first-order ellipsoid) may differ from a strict build in the last bit.
# No flag reassociates or contracts, so every pose's result is the same in the vectorised loop, its
# scalar remainder, the serial and the parallel build (what keeps accuracy maps bit-identical for any
# chunking). Flags that assume finite inputs ('nnan', 'ninf') are not used.
_FLAGS = {"nsz", "arcp"}


def _compile(fn, parallel: bool):
    """``fn`` compiled (cached on disk) serial or parallel.

    numba's cache names its files after the function's qualified name and does not tell the serial
    and the parallel build of one Python function apart: whichever was compiled first was loaded for
    both (the parallel kernels then ran on one thread). Each build therefore compiles its own copy
    of the function, named ``<name>_serial`` or ``<name>_parallel``.
    """
    suffix = "_parallel" if parallel else "_serial"
    g = types.FunctionType(fn.__code__, fn.__globals__, fn.__name__ + suffix, fn.__defaults__, fn.__closure__)
    g.__qualname__ = fn.__qualname__ + suffix
    g.__doc__ = fn.__doc__
    return numba.njit(cache=True, parallel=parallel, fastmath=_FLAGS)(g)


_sincos_nb = numba.njit(cache=True, fastmath=_FLAGS)(_sincos)
_serial = _compile(_chain, parallel=False)
_parallel = _compile(_chain, parallel=True)


def chain(params, delta, q, revolute, modified, base, tool, n_out, frames):
    """Run the chain kernel; returns ``(n_out, 4, 4)`` or ``(n_out, n + 2, 4, 4)`` when ``frames``.

    ``params (n, 4)`` is the nominal table, ``delta`` ``None`` or deviations ``(1 or n_out, n, 4)``
    added to it (one table for all poses, or one per pose), ``q (1 or n_out, n)`` the joints.
    """
    n = revolute.shape[0]
    if delta is None or delta.shape[0] == 1:  # one table for every pose: fold the deviation in
        table = params if delta is None else params + delta[0]
        delta = np.zeros((1, n, 4))
    else:
        table = params
    table = np.ascontiguousarray(table, dtype=np.float64).reshape(1, n, 4)
    out = np.empty((n_out, n + 2 if frames else 1, 4, 4))
    kernel = _parallel if n_out >= PARALLEL_MIN else _serial
    eye = np.eye(4)
    kernel(table, delta, np.cos(table[:, :, 0]), np.sin(table[:, :, 0]), q, revolute, modified, base, tool,
           bool((base == eye).all()), bool((tool == eye).all()), n_out, out, frames)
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


_twists_serial = _compile(_twists, parallel=False)
_twists_parallel = _compile(_twists, parallel=True)


def twists(F, modified, out):
    """Run the parameter-Jacobian kernel on raw frames into ``out (N, 6, n, 4)`` (C-contiguous)."""
    kernel = _twists_parallel if F.shape[0] >= PARALLEL_MIN else _twists_serial
    kernel(F, modified, out)


def _pose_error_rows(A, B, position, out, near_pi, start, stop):
    """Rows ``start:stop`` of :func:`_pose_error`."""
    na = A.shape[0]
    nb = B.shape[0]
    o = 3 if position else 0
    for i in range(start, stop):
        ia = i if na > 1 else 0
        ib = i if nb > 1 else 0
        # the entries of E = A_R B_Rᵀ that the rotation vector needs (its skew part and trace)
        e00 = A[ia, 0, 0] * B[ib, 0, 0] + A[ia, 0, 1] * B[ib, 0, 1] + A[ia, 0, 2] * B[ib, 0, 2]
        e11 = A[ia, 1, 0] * B[ib, 1, 0] + A[ia, 1, 1] * B[ib, 1, 1] + A[ia, 1, 2] * B[ib, 1, 2]
        e22 = A[ia, 2, 0] * B[ib, 2, 0] + A[ia, 2, 1] * B[ib, 2, 1] + A[ia, 2, 2] * B[ib, 2, 2]
        e01 = A[ia, 0, 0] * B[ib, 1, 0] + A[ia, 0, 1] * B[ib, 1, 1] + A[ia, 0, 2] * B[ib, 1, 2]
        e10 = A[ia, 1, 0] * B[ib, 0, 0] + A[ia, 1, 1] * B[ib, 0, 1] + A[ia, 1, 2] * B[ib, 0, 2]
        e02 = A[ia, 0, 0] * B[ib, 2, 0] + A[ia, 0, 1] * B[ib, 2, 1] + A[ia, 0, 2] * B[ib, 2, 2]
        e20 = A[ia, 2, 0] * B[ib, 0, 0] + A[ia, 2, 1] * B[ib, 0, 1] + A[ia, 2, 2] * B[ib, 0, 2]
        e12 = A[ia, 1, 0] * B[ib, 2, 0] + A[ia, 1, 1] * B[ib, 2, 1] + A[ia, 1, 2] * B[ib, 2, 2]
        e21 = A[ia, 2, 0] * B[ib, 1, 0] + A[ia, 2, 1] * B[ib, 1, 1] + A[ia, 2, 2] * B[ib, 1, 2]
        vx = 0.5 * (e21 - e12)
        vy = 0.5 * (e02 - e20)
        vz = 0.5 * (e10 - e01)
        s = np.sqrt(vx * vx + vy * vy + vz * vz)
        cos = 0.5 * (e00 + e11 + e22 - 1.0)
        if s < 1e-12:
            scale = 1.0
        elif cos > 0.0 and s < 1e-3 * cos:
            # small angles (every Monte Carlo error): atan(t)/s = (1 - t²/3 + t⁴/5 - ...)/cos with
            # t = s/cos < 1e-3; the first omitted term is below 1.5e-19 of the result. No libm call.
            t2 = (s / cos) * (s / cos)
            scale = (1.0 - t2 * (1.0 / 3.0 - t2 * 0.2)) / cos
        else:
            scale = np.arctan2(s, cos) / s
        out[i, o] = vx * scale
        out[i, o + 1] = vy * scale
        out[i, o + 2] = vz * scale
        near_pi[i] = cos < -0.99
        if position:
            for r in range(3):
                out[i, r] = A[ia, r, 3] - B[ib, r, 3]


_pose_error_rows_nb = numba.njit(cache=True, fastmath=_FLAGS)(_pose_error_rows)


def _pose_error(A, B, position, out, near_pi):
    """Pose error of ``A`` relative to ``B`` (``(Na or 1, k, k)`` and ``(Nb or 1, k, k)``, k = 3 or 4).

    Writes ``out[i] = (A_p - B_p, log(A_R B_Rᵀ))`` (``position``) or the rotation vector alone, the
    same formulas as :func:`kin.kinematics.rotation_error`, and flags in ``near_pi`` the poses whose
    rotation angle is close to pi (cos < -0.99), where the caller recomputes the axis.
    """
    n = out.shape[0]
    for b in numba.prange((n + BLOCK - 1) // BLOCK):
        _pose_error_rows_nb(A, B, position, out, near_pi, b * BLOCK, min(n, (b + 1) * BLOCK))


_pose_error_serial = _compile(_pose_error, parallel=False)
_pose_error_parallel = _compile(_pose_error, parallel=True)


def pose_error(A, B, position, n_out):
    """Run the pose-error kernel; returns ``(n_out, 6 or 3)`` and the ``(n_out,)`` near-pi flags."""
    out = np.empty((n_out, 6 if position else 3))
    near_pi = np.empty(n_out, dtype=np.bool_)
    kernel = _pose_error_parallel if n_out >= PARALLEL_MIN else _pose_error_serial
    kernel(A, B, position, out, near_pi)
    return out, near_pi


# -- first-order accuracy per pose: eq. (10)-(11) bounds and the position ellipsoid ----------------


def _first_order_rows(G, B, var, scale, axis, radii, start, stop):
    """Rows ``start:stop`` of :func:`_first_order`."""
    n = G.shape[2]
    for i in range(start, stop):
        e0 = 0.0
        e1 = 0.0
        e2 = 0.0
        c00 = 0.0
        c11 = 0.0
        c22 = 0.0
        c01 = 0.0
        c02 = 0.0
        c12 = 0.0
        for j in range(n):
            for k in range(4):
                g0 = G[i, 0, j, k]
                g1 = G[i, 1, j, k]
                g2 = G[i, 2, j, k]
                b = B[j, k]
                v = var[j, k]
                e0 += abs(g0) * b
                e1 += abs(g1) * b
                e2 += abs(g2) * b
                c00 += g0 * g0 * v
                c11 += g1 * g1 * v
                c22 += g2 * g2 * v
                c01 += g0 * g1 * v
                c02 += g0 * g2 * v
                c12 += g1 * g2 * v
        axis[i, 0] = e0
        axis[i, 1] = e1
        axis[i, 2] = e2
        # eigenvalues of the symmetric 3x3 covariance in closed form (the trigonometric solution of
        # the characteristic cubic), largest first
        qm = (c00 + c11 + c22) / 3.0
        d0 = c00 - qm
        d1 = c11 - qm
        d2 = c22 - qm
        p2 = d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * (c01 * c01 + c02 * c02 + c12 * c12)
        if p2 <= 0.0:
            l1 = qm
            l2 = qm
            l3 = qm
        else:
            p = np.sqrt(p2 / 6.0)
            det = d0 * (d1 * d2 - c12 * c12) - c01 * (c01 * d2 - c12 * c02) + c02 * (c01 * c12 - d1 * c02)
            r = 0.5 * det / (p * p * p)
            r = min(1.0, max(-1.0, r))
            phi = np.arccos(r) / 3.0
            l1 = qm + 2.0 * p * np.cos(phi)
            l3 = qm + 2.0 * p * np.cos(phi + 2.0 * np.pi / 3.0)
            l2 = 3.0 * qm - l1 - l3
        radii[i, 0] = scale * np.sqrt(max(l1, 0.0))
        radii[i, 1] = scale * np.sqrt(max(l2, 0.0))
        radii[i, 2] = scale * np.sqrt(max(l3, 0.0))


_first_order_rows_nb = numba.njit(cache=True, fastmath=_FLAGS)(_first_order_rows)


def _first_order(G, B, var, scale, axis, radii):
    """Per pose, from the parameter Jacobian ``G (N, 6, n, 4)`` (position rows used): the first-order
    bounds ``axis (N, 3) = Σ |G| B`` and the semi-axes ``radii (N, 3)`` (largest first) of the
    position ellipsoid ``scale · sqrt(eig(G diag(var) Gᵀ))``."""
    N = axis.shape[0]
    for b in numba.prange((N + BLOCK - 1) // BLOCK):
        _first_order_rows_nb(G, B, var, scale, axis, radii, b * BLOCK, min(N, (b + 1) * BLOCK))


_first_order_serial = _compile(_first_order, parallel=False)
_first_order_parallel = _compile(_first_order, parallel=True)


def first_order(G, B, var, scale):
    """Run the first-order kernel; returns ``axis (N, 3)`` and ``radii (N, 3)`` (see :func:`_first_order`)."""
    N = G.shape[0]
    axis = np.empty((N, 3))
    radii = np.empty((N, 3))
    kernel = _first_order_parallel if N >= PARALLEL_MIN else _first_order_serial
    kernel(G, np.ascontiguousarray(B, dtype=np.float64), np.ascontiguousarray(var, dtype=np.float64), float(scale),
           axis, radii)
    return axis, radii
