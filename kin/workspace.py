"""The workspace questions: where is this arm accurate?

:func:`sample` draws joint vectors within the joint limits: scrambled Sobol points
(:class:`scipy.stats.qmc.Sobol`, low discrepancy, reproducible from ``seed``) or plain uniform ones.
:func:`accuracy_map` evaluates the first-order accuracy (eq. 10–11 bounds, the position ellipsoid)
and optionally a Monte Carlo on the exact kinematics at every pose, in chunks of bounded memory,
in-process or as tasks on a Dask cluster, with identical results. :func:`plot_map` draws it.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from . import _kernels
from .kinematics import fkine, param_jacobian
from .robot import DHRobot
from .tolerances import Tolerances, check_distribution, parameter_std

SAMPLE_METHODS = ("sobol", "uniform")


def joint_box(robot: DHRobot) -> np.ndarray:
    """``(n, 2)`` joint ranges to sample from [rad or m]: the robot's limits, with revolute ranges
    clipped to one turn (±π where a revolute joint has no limits). A prismatic joint without limits
    has no natural range and raises ``ValueError``."""
    if robot.qlim is not None:
        lim = np.array(robot.qlim, dtype=float)
    else:
        lim = np.tile([-math.pi, math.pi], (robot.n, 1))
        if not robot.is_revolute.all():
            bad = [i + 1 for i in np.flatnonzero(~robot.is_revolute)]
            raise ValueError(f"robot {robot.name!r}: prismatic joint(s) {bad} have no qlim to sample within")
    rev = robot.is_revolute
    span = lim[:, 1] - lim[:, 0]
    over = rev & (span > 2 * math.pi)
    centre = 0.5 * (lim[:, 0] + lim[:, 1])
    lim[over, 0] = centre[over] - math.pi
    lim[over, 1] = centre[over] + math.pi
    return lim


def sample(robot: DHRobot, n: int, method: str = "sobol", seed: int | np.random.Generator | None = 0,
           margin: float = 0.0) -> np.ndarray:
    """``(n, dof)`` joint vectors within the joint limits [rad or m].

    Args:
        robot: the arm.
        n: number of joint vectors (≥ 1). Sobol points are balanced for powers of two; other
            counts are allowed (the first ``n`` points of the scrambled sequence).
        method: ``"sobol"`` (scrambled, :mod:`scipy.stats.qmc`) or ``"uniform"`` (independent draws).
        seed: an int, a ``numpy.random.Generator`` or ``None``; the same seed gives the same points.
        margin: fraction of each joint range left free at both ends (0 ≤ margin < 0.5), to keep away
            from the joint stops.
    """
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ValueError(f"n: expected a whole number >= 1, got {n!r}")
    if method not in SAMPLE_METHODS:
        raise ValueError(f"method: expected one of {SAMPLE_METHODS}, got {method!r}")
    margin = float(margin)
    if not (0.0 <= margin < 0.5):
        raise ValueError(f"margin: expected 0 <= margin < 0.5, got {margin!r}")
    lim = joint_box(robot)
    lo = lim[:, 0] + margin * (lim[:, 1] - lim[:, 0])
    hi = lim[:, 1] - margin * (lim[:, 1] - lim[:, 0])
    if method == "sobol":
        from scipy.stats import qmc

        m = max(0, math.ceil(math.log2(n)))  # draw a balanced 2^m block, keep its first n points
        u = qmc.Sobol(d=robot.n, scramble=True, seed=seed).random_base2(m)[: int(n)]
    else:
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        u = rng.random((int(n), robot.n))
    return lo + u * (hi - lo)


# -- accuracy over the workspace ---------------------------------------------------------------------

MODES = ("accuracy", "repeatability")

SEED_BLOCK = 64
"""Poses per seed block: the Monte Carlo draws of poses ``[64 b, 64 b + 64)`` come from one stream,
``numpy.random.SeedSequence(seed).spawn(...)[b]``, whatever the chunk size or the worker."""

MC_BATCH = 1 << 14
"""Perturbed poses per kernel call in the Monte Carlo (~6 MB of scratch). Small batches stay in the
caches and in the allocator's heap: at 2^18 every batch was fresh pages, and the map ~1.8x slower."""

FO_BATCH = 1 << 12
"""Poses per kernel call of the first-order part, for the same reason."""

FIRST_ORDER_CHUNK = 1 << 16
"""Default chunk (poses per task) without Monte Carlo."""

MAX_POSES = 10_000_000
"""Largest map accepted: its result arrays take 144 bytes a pose (1.4 GB at 10 M poses)."""


def _check_int(name: str, value, minimum: int, maximum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < minimum:
        raise ValueError(f"{name}: expected a whole number >= {minimum}, got {value!r}")
    if maximum is not None and value > maximum:
        raise ValueError(f"{name}: at most {maximum:,} allowed, got {value:,}")
    return int(value)


def _entropy(seed) -> int:
    """The seed as a non-negative int (``None``: fresh entropy, recorded so the map can be redone)."""
    if seed is None:
        return int(np.random.SeedSequence().entropy)
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed: expected a non-negative integer or None, got {seed!r}")
    return int(seed)


def block_rng(seed: int, block: int) -> np.random.Generator:
    """The generator of seed block ``block``: ``SeedSequence(seed).spawn(block + 1)[block]``, built
    directly (a child's spawn key is its index)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(int(block),)))


class _Draws:
    """Deviations ``(k, n, 4)`` within the tolerances from a given generator (uniform ±Δ, or normal
    with σ = Δ / k_sigma); parameters with a zero bound stay exactly zero."""

    def __init__(self, robot: DHRobot, tol: Tolerances, distribution: str, k_sigma: float):
        check_distribution(distribution)
        B = tol.as_array(robot.n)
        self.n = robot.n
        self.mask = B > 0
        self.idx = np.flatnonzero(self.mask.ravel())
        self.lim = B[self.mask]
        self.sd = parameter_std(B, distribution, k_sigma)[self.mask]
        self.distribution = distribution

    def fill(self, rng: np.random.Generator, out: np.ndarray) -> None:
        """Draw ``out.shape[0]`` deviations into ``out (k, n * 4)`` (C-contiguous), in place."""
        m = self.idx.size
        if m == self.n * 4:  # every parameter uncertain: draw straight into the output
            x = out
        else:
            out[...] = 0.0
            x = np.empty((out.shape[0], m))
        if self.distribution == "uniform":
            rng.random(out=x)
            x *= 2.0
            x -= 1.0
            x *= self.lim
        else:
            rng.standard_normal(out=x)
            x *= self.sd
        if x is not out:
            out[:, self.idx] = x


def _mode_tolerances(robot: DHRobot, tol: Tolerances, mode: str) -> Tolerances:
    if not isinstance(tol, Tolerances):
        raise TypeError(f"tol: expected kin.Tolerances, got {type(tol).__name__}")
    if mode not in MODES:
        raise ValueError(f"mode: expected one of {MODES}, got {mode!r}")
    return tol.repeatability(robot.joint_types) if mode == "repeatability" else tol


def _map_chunk(robot: DHRobot, q: np.ndarray, start: int, tol: Tolerances, n_samples: int, distribution: str,
               k_sigma: float, scale: float, seed: int) -> dict[str, np.ndarray]:
    """One chunk of :func:`accuracy_map`: poses ``start .. start + len(q)`` of the map.

    A pure function of its arguments (it runs as a task on a Dask worker just as well).
    """
    B = tol.as_array(robot.n)
    var = parameter_std(B, distribution, k_sigma) ** 2
    N = q.shape[0]
    p0 = np.empty((N, 3))
    axis = np.empty((N, 3))
    radii = np.empty((N, 3))
    for s in range(0, N, FO_BATCH):
        e = min(N, s + FO_BATCH)
        p0[s:e] = fkine(robot, q[s:e])[:, :3, 3]
        axis[s:e], radii[s:e] = _kernels.first_order(param_jacobian(robot, q[s:e]), B, var, scale)
    out = {"position": p0, "axis": axis, "radii": radii}
    if n_samples:
        out["mc_rms"], out["mc_max"] = _monte_carlo_chunk(robot, q, p0, start, tol, n_samples, distribution,
                                                          k_sigma, seed)
    return out


def _monte_carlo_chunk(robot, q, p0, start, tol, n_samples, distribution, k_sigma, seed):
    """rms and max of ``|e_p|`` over ``n_samples`` perturbed robots at each pose of the chunk.

    The draws of pose ``g`` are the ``(g mod SEED_BLOCK)``-th of its block's stream: a chunk that
    starts inside a block draws (and drops) the block's earlier poses first, so any chunking
    gives the same numbers.
    """
    N = q.shape[0]
    n = robot.n
    draws = _Draws(robot, tol, distribution, k_sigma)
    rms = np.empty(N)
    mx = np.empty(N)
    per = max(1, MC_BATCH // n_samples)
    base, tool = np.ascontiguousarray(robot.base), np.ascontiguousarray(robot.tool)
    scratch = np.empty((n_samples, n * 4))
    rng, block = None, -1
    i = 0
    while i < N:
        j = min(N, i + per)
        D = np.empty((j - i, n_samples, n * 4))
        for g in range(i, j):
            b = (start + g) // SEED_BLOCK
            if b != block:
                rng, block = block_rng(seed, b), b
                for _ in range(b * SEED_BLOCK, start + g):  # a chunk starting inside a block
                    draws.fill(rng, scratch)
            draws.fill(rng, D[g - i])
        # the kernel directly: the deviations are finite by construction, q repeats per sample
        qf = np.repeat(q[i:j], n_samples, axis=0)
        T = _kernels.chain(robot.params, D.reshape(-1, n, 4), qf, robot.is_revolute, robot.modified, base, tool,
                           qf.shape[0], False)
        e = T[:, :3, 3].reshape(j - i, n_samples, 3) - p0[i:j, None, :]
        sq = np.einsum("pki,pki->pk", e, e)
        rms[i:j] = np.sqrt(sq.mean(axis=1))
        mx[i:j] = np.sqrt(sq.max(axis=1))
        i = j
    return rms, mx


@dataclasses.dataclass(frozen=True, eq=False)
class AccuracyMap:
    """Tool error over a set of poses (SI: metres, radians). Arrays are per pose, in input order.

    Attributes:
        q: ``(N, n)`` joint values.
        position: ``(N, 3)`` nominal tool point in the world frame.
        axis: ``(N, 3)`` first-order per-axis bounds ``|e_x|, |e_y|, |e_z|`` (seed eq. 10).
        e_g: ``(N,)`` the global error of eq. (11), ``|axis|``.
        radii: ``(N, 3)`` semi-axes of the ``confidence`` position ellipsoid, largest first.
        mc_rms, mc_max: ``(N,)`` rms and maximum of ``|e_p|`` over ``n_samples`` perturbed robots
            on the exact kinematics (``None`` without Monte Carlo).
        robot_name, joint_types, base: the arm (``base`` is its world-from-base transform; the
            "base axis" is its z axis).
        mode, tolerances, confidence, n_samples, distribution, k_sigma, seed: how it was made
            (``tolerances`` as :meth:`Tolerances.to_mm_deg` of the bounds used; ``seed`` the
            integer that reproduces the Monte Carlo).
    """

    q: np.ndarray
    position: np.ndarray
    axis: np.ndarray
    e_g: np.ndarray
    radii: np.ndarray
    mc_rms: np.ndarray | None
    mc_max: np.ndarray | None
    robot_name: str
    joint_types: str
    base: np.ndarray
    mode: str
    tolerances: dict
    confidence: float
    n_samples: int
    distribution: str
    k_sigma: float
    seed: int

    def __len__(self) -> int:
        return int(self.q.shape[0])

    # -- geometry -------------------------------------------------------------------------------
    def local_position(self) -> np.ndarray:
        """``(N, 3)`` tool points in the robot's base frame (before ``base``) [m]."""
        R, t = self.base[:3, :3], self.base[:3, 3]
        return (self.position - t) @ R

    @property
    def reach(self) -> np.ndarray:
        """``(N,)`` distance of the tool point from the base axis (the base frame's z axis) [m]."""
        p = self.local_position()
        return np.hypot(p[:, 0], p[:, 1])

    @property
    def distance(self) -> np.ndarray:
        """``(N,)`` distance of the tool point from the base frame's origin [m]."""
        return np.linalg.norm(self.local_position(), axis=-1)

    @property
    def height(self) -> np.ndarray:
        """``(N,)`` height of the tool point along the base axis [m]."""
        return self.local_position()[:, 2]

    def q_display(self, q: np.ndarray) -> list[float]:
        """Joint values in degrees (revolute) or mm (prismatic)."""
        rev = np.array([c == "R" for c in self.joint_types])
        return np.where(rev, np.degrees(q), q * 1e3).tolist()

    # -- summary ----------------------------------------------------------------------------------
    def summary(self, worst_fraction: float = 0.01) -> dict:
        """Percentiles (50/90/99/max) in mm, the pose of the maximum, and where the worst region is.

        The worst region is the ``worst_fraction`` of poses with the largest e_g (at least one): its
        range of reach (distance from the base axis) and height against the whole map's.
        """
        def pct(x):
            x = np.asarray(x) * 1e3
            p50, p90, p99 = np.percentile(x, [50, 90, 99])
            return {"p50": float(p50), "p90": float(p90), "p99": float(p99), "max": float(x.max()),
                    "mean": float(x.mean())}

        i = int(np.argmax(self.e_g))
        reach, height, dist = self.reach, self.height, self.distance
        k = max(1, int(round(worst_fraction * len(self))))
        worst = np.argsort(self.e_g, kind="stable")[-k:]

        def span(x):
            x = np.asarray(x) * 1e3
            return {"min": float(x.min()), "median": float(np.median(x)), "max": float(x.max())}

        out = {
            "robot": self.robot_name,
            "poses": len(self),
            "mode": self.mode,
            "tolerances": self.tolerances,
            "confidence": self.confidence,
            "e_g_mm": pct(self.e_g),
            "largest_radius_mm": pct(self.radii[:, 0]),
            "max_pose": {
                "index": i,
                "q": self.q_display(self.q[i]),
                "q_units": "deg (revolute), mm (prismatic)",
                "position_mm": (self.position[i] * 1e3).tolist(),
                "e_g_mm": float(self.e_g[i] * 1e3),
                "reach_mm": float(reach[i] * 1e3),
                "height_mm": float(height[i] * 1e3),
            },
            "worst_region": {
                "fraction": worst_fraction,
                "poses": k,
                "e_g_from_mm": float(self.e_g[worst].min() * 1e3),
                "reach_mm": span(reach[worst]),
                "height_mm": span(height[worst]),
                "distance_mm": span(dist[worst]),
                "reach_all_mm": span(reach),
                "height_all_mm": span(height),
                "distance_all_mm": span(dist),
                "spearman_e_g_reach": _spearman(self.e_g, reach),
                "spearman_e_g_distance": _spearman(self.e_g, dist),
            },
        }
        if self.mc_rms is not None:
            out["monte_carlo"] = {
                "samples_per_pose": self.n_samples,
                "distribution": self.distribution,
                "seed": self.seed,
                "rms_mm": pct(self.mc_rms),
                "max_mm": pct(self.mc_max),
            }
        return out

    def conclusion(self, summary: dict | None = None) -> str:
        """Two sentences: the spread of e_g over the map and where its worst region is."""
        s = summary or self.summary()
        e, w, mp = s["e_g_mm"], s["worst_region"], s["max_pose"]
        rho, rho_d = w["spearman_e_g_reach"], w["spearman_e_g_distance"]

        def trend(r, what):
            return (f"e_g grows with the {what}" if r > 0.3 else f"e_g falls with the {what}" if r < -0.3
                    else f"e_g depends little on the {what}") + f" (Spearman ρ = {r:.2f})"
        return (
            f"Over {s['poses']:,} poses of the {s['robot']} ({s['mode']}), the first-order global error e_g has "
            f"median {e['p50']:.4g} mm, 99th percentile {e['p99']:.4g} mm and maximum {e['max']:.4g} mm "
            f"(at q = [{', '.join(f'{v:.1f}' for v in mp['q'])}], tool {mp['reach_mm']:.0f} mm from the base axis, "
            f"{mp['height_mm']:.0f} mm high). "
            f"The worst {w['fraction']:.0%} (e_g ≥ {w['e_g_from_mm']:.4g} mm) lie {w['reach_mm']['min']:.0f}–"
            f"{w['reach_mm']['max']:.0f} mm from the base axis (median {w['reach_mm']['median']:.0f} mm; all poses: "
            f"median {w['reach_all_mm']['median']:.0f} mm, up to {w['reach_all_mm']['max']:.0f} mm) at heights "
            f"{w['height_mm']['min']:.0f}–{w['height_mm']['max']:.0f} mm and {w['distance_mm']['min']:.0f}–"
            f"{w['distance_mm']['max']:.0f} mm from the base origin (all poses: median "
            f"{w['distance_all_mm']['median']:.0f} mm); {trend(rho, 'distance from the base axis')}, "
            f"{trend(rho_d, 'distance from the base origin')}."
        )

    # -- files ------------------------------------------------------------------------------------
    _ARRAYS = ("q", "position", "axis", "e_g", "radii", "mc_rms", "mc_max", "base")
    _META = ("robot_name", "joint_types", "mode", "tolerances", "confidence", "n_samples", "distribution",
             "k_sigma", "seed")

    def save(self, path: str | Path) -> Path:
        """Write the map as ``.npz`` (arrays, and the settings as JSON); :meth:`load` reads it back."""
        path = Path(path)
        arrays = {k: getattr(self, k) for k in self._ARRAYS if getattr(self, k) is not None}
        meta = {k: getattr(self, k) for k in self._META}
        meta["format"] = "armtol.accuracy_map/1"
        with path.open("wb") as fh:
            np.savez_compressed(fh, meta=np.array(json.dumps(meta)), **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> AccuracyMap:
        with np.load(Path(path), allow_pickle=False) as z:
            try:
                meta = json.loads(str(z["meta"]))
            except KeyError:
                raise ValueError(f"{path}: not an armtol accuracy map (no 'meta' entry)") from None
            if meta.pop("format", None) != "armtol.accuracy_map/1":
                raise ValueError(f"{path}: not an armtol accuracy map (format {meta.get('format')!r})")
            arrays = {k: (z[k] if k in z.files else None) for k in cls._ARRAYS}
        return cls(**arrays, **meta)

    def to_csv(self, path: str | Path) -> Path:
        """One row a pose: joints (deg / mm), tool point, per-axis bounds, e_g, radii [mm] (and MC)."""
        path = Path(path)
        n = self.q.shape[1]
        rev = np.array([c == "R" for c in self.joint_types])
        head = [f"q{i + 1}_{'deg' if rev[i] else 'mm'}" for i in range(n)]
        head += ["x_mm", "y_mm", "z_mm", "ex_mm", "ey_mm", "ez_mm", "e_g_mm", "r1_mm", "r2_mm", "r3_mm"]
        cols = [np.where(rev, np.degrees(self.q), self.q * 1e3), self.position * 1e3, self.axis * 1e3,
                self.e_g[:, None] * 1e3, self.radii * 1e3]
        if self.mc_rms is not None:
            head += ["mc_rms_mm", "mc_max_mm"]
            cols += [self.mc_rms[:, None] * 1e3, self.mc_max[:, None] * 1e3]
        np.savetxt(path, np.hstack(cols), delimiter=",", header=",".join(head), comments="", fmt="%.10g")
        return path


def _spearman(x, y) -> float:
    from scipy import stats

    if len(x) < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return 0.0
    return float(stats.spearmanr(x, y).statistic)


def _chunk_starts(N: int, chunk: int) -> list[tuple[int, int]]:
    return [(s, min(N, s + chunk)) for s in range(0, N, chunk)]


def accuracy_map(
    robot: DHRobot,
    q,
    tol: Tolerances,
    mode: str = "accuracy",
    n_samples: int = 0,
    confidence: float = 0.95,
    chunk: int | None = None,
    client=None,
    seed: int | None = 0,
    distribution: str = "uniform",
    k_sigma: float = 3.0,
    progress: Callable[[int, int], None] | None = None,
) -> AccuracyMap:
    """First-order accuracy (and optionally Monte Carlo) at every pose of ``q (N, n)``.

    Per pose: the tool point, the per-axis bounds of eq. (10) and e_g of eq. (11) over the tolerance
    box (as :func:`kin.worst_case`), the semi-axes of the ``confidence`` position ellipsoid of the
    first-order covariance (as :func:`kin.ellipsoid`, parameters independent with the standard
    deviations of :func:`kin.parameter_std`), and with ``n_samples > 0`` the rms and maximum of the
    exact position error ``|FK(perturbed) - FK(nominal)|`` over ``n_samples`` perturbed robots drawn
    anew at each pose.

    Args:
        mode: ``"accuracy"`` (every tolerance) or ``"repeatability"`` (joint variables only).
        chunk: poses per task (default 65 536, or about 10⁶ perturbed poses with Monte Carlo). Memory
            is bounded by the chunk (and :data:`MC_BATCH`), not by ``N × n_samples``.
        client: a ``dask.distributed.Client``: the chunks run as tasks on its workers. The result
            is bit-for-bit the one computed in-process, for any chunk size and worker count: the
            Monte Carlo draws of poses in seed block b (:data:`SEED_BLOCK` poses) come from
            ``SeedSequence(seed).spawn(...)[b]`` whichever task computes them.
        seed: a non-negative integer, or ``None`` for fresh entropy (recorded in ``.seed``).
        distribution, k_sigma: the deviations' distribution (uniform on ±Δ, or normal with
            σ = Δ / k_sigma), for the ellipsoid and the Monte Carlo alike.
        progress: ``progress(done_poses, total_poses)`` after each chunk.
    """
    q = robot.check_q(q)
    if q.ndim != 2:
        raise ValueError(f"q: expected joint vectors of shape (N, {robot.n}), got {q.shape}")
    N = _check_int("q: number of poses", q.shape[0], 1, MAX_POSES)
    n_samples = _check_int("n_samples", n_samples, 0)
    if n_samples == 1:
        raise ValueError("n_samples: a Monte Carlo needs at least 2 samples a pose (or 0 for none)")
    if not (0.0 < confidence < 1.0):
        raise ValueError(f"confidence: expected a probability in (0, 1), got {confidence!r}")
    check_distribution(distribution)
    if not (k_sigma > 0 and math.isfinite(k_sigma)):
        raise ValueError(f"k_sigma: expected a positive number, got {k_sigma!r}")
    tol_m = _mode_tolerances(robot, tol, mode)
    if chunk is None:
        chunk = FIRST_ORDER_CHUNK if not n_samples else max(SEED_BLOCK, (1 << 20) // n_samples)
    chunk = _check_int("chunk", chunk, 1)
    seed = _entropy(seed)
    from scipy import stats

    scale = math.sqrt(stats.chi2.ppf(confidence, 3))
    q = np.ascontiguousarray(q)
    pieces = _chunk_starts(N, chunk)
    args = (tol_m, n_samples, distribution, float(k_sigma), scale, seed)
    results: list[dict | None] = [None] * len(pieces)
    done = 0
    if client is None:
        for j, (s, e) in enumerate(pieces):
            results[j] = _map_chunk(robot, q[s:e], s, *args)
            done += e - s
            if progress is not None:
                progress(done, N)
    else:
        from distributed import as_completed

        futures = {client.submit(_map_chunk, robot, q[s:e], s, *args, pure=False): j for j, (s, e) in enumerate(pieces)}
        for fut in as_completed(list(futures)):
            j = futures[fut]
            results[j] = fut.result()
            s, e = pieces[j]
            done += e - s
            if progress is not None:
                progress(done, N)
            fut.release()

    def cat(key):
        return np.concatenate([r[key] for r in results]) if key in results[0] else None

    axis = cat("axis")
    return AccuracyMap(
        q=q,
        position=cat("position"),
        axis=axis,
        e_g=np.sqrt((axis**2).sum(-1)),
        radii=cat("radii"),
        mc_rms=cat("mc_rms"),
        mc_max=cat("mc_max"),
        robot_name=robot.name,
        joint_types=robot.joint_types,
        base=np.array(robot.base),
        mode=mode,
        tolerances=tol_m.to_mm_deg(),
        confidence=float(confidence),
        n_samples=n_samples,
        distribution=distribution,
        k_sigma=float(k_sigma),
        seed=seed,
    )


# -- figures -----------------------------------------------------------------------------------------

PLOT_POINTS = 200_000
"""At most this many poses are drawn in a scatter view (a fixed random subset of larger maps)."""


def plot_map(result: AccuracyMap, folder: str | Path, section_z: float | None = None,
             section_half: float | None = None, value: str = "e_g") -> dict[str, Path]:
    """Matplotlib figures of a map into ``folder``; returns ``{name: path}``.

    - ``views.png``: tool points in XY, XZ and YZ coloured by ``value`` [mm] with a colour bar;
    - ``section.png``: the points within ``section_half`` of the height ``section_z`` [m, world z]
      (default: the median height, ± 2.5 % of the height range), in XY;
    - ``histogram.png``: the distribution of ``value``;
    - ``reach.png``: ``value`` against the distance from the base axis.

    ``value`` is ``"e_g"``, ``"radius"`` (largest semi-axis), ``"mc_rms"`` or ``"mc_max"``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    vals = {"e_g": result.e_g, "radius": result.radii[:, 0], "mc_rms": result.mc_rms, "mc_max": result.mc_max}
    if value not in vals or vals[value] is None:
        raise ValueError(f"value: expected one of {[k for k, v in vals.items() if v is not None]}, got {value!r}")
    label = {"e_g": "e_g (eq. 11)", "radius": "largest ellipsoid semi-axis", "mc_rms": "Monte Carlo rms |e|",
             "mc_max": "Monte Carlo max |e|"}[value] + " [mm]"
    v = vals[value] * 1e3
    P = result.position * 1e3
    N = len(result)
    pick = np.arange(N)
    if N > PLOT_POINTS:
        pick = np.sort(np.random.default_rng(0).choice(N, PLOT_POINTS, replace=False))
    order = pick[np.argsort(v[pick], kind="stable")]  # the largest errors drawn last, on top
    size = max(0.5, min(12.0, 4000.0 / max(1, pick.size) ** 0.8))
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = {}
    vmin, vmax = float(v.min()), float(v.max())
    title = f"{result.robot_name}, {result.mode}, {N:,} poses"

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.8), constrained_layout=True)
    for ax, (i, j, name) in zip(axes, ((0, 1, "XY"), (0, 2, "XZ"), (1, 2, "YZ")), strict=True):
        sc = ax.scatter(P[order, i], P[order, j], c=v[order], s=size, cmap="viridis", vmin=vmin, vmax=vmax,
                        linewidths=0)
        ax.set_xlabel(f"{'xyz'[i]} [mm]")
        ax.set_ylabel(f"{'xyz'[j]} [mm]")
        ax.set_title(f"{name} view")
        ax.set_aspect("equal", adjustable="datalim")
    fig.colorbar(sc, ax=axes, label=label, shrink=0.9)
    fig.suptitle(title)
    out["views"] = folder / "views.png"
    fig.savefig(out["views"], dpi=110)
    plt.close(fig)

    z = P[:, 2]
    z0 = float(np.median(z)) if section_z is None else float(section_z) * 1e3
    half = 0.025 * float(np.ptp(z)) if section_half is None else float(section_half) * 1e3
    half = max(half, 1e-6)
    sel = np.flatnonzero(np.abs(z - z0) <= half)
    fig, ax = plt.subplots(figsize=(6.4, 5.6), constrained_layout=True)
    if sel.size:
        sel = sel[np.argsort(v[sel], kind="stable")]
        sc = ax.scatter(P[sel, 0], P[sel, 1], c=v[sel], s=max(2.0, size * 3), cmap="viridis", vmin=vmin, vmax=vmax,
                        linewidths=0)
        fig.colorbar(sc, ax=ax, label=label)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title(f"section z = {z0:.0f} ± {half:.0f} mm ({sel.size:,} poses)")
    out["section"] = folder / "section.png"
    fig.savefig(out["section"], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6.4, 4.2), constrained_layout=True)
    ax.hist(v, bins=80, color="tab:blue")
    for p, ls in ((50, "-"), (99, "--")):
        x = float(np.percentile(v, p))
        ax.axvline(x, color="k", ls=ls, lw=1, label=f"{p}th percentile {x:.4g} mm")
    ax.set_xlabel(label)
    ax.set_ylabel("poses")
    ax.legend()
    ax.set_title(title)
    out["histogram"] = folder / "histogram.png"
    fig.savefig(out["histogram"], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6.4, 4.2), constrained_layout=True)
    ax.scatter(result.reach[pick] * 1e3, v[pick], s=max(0.5, size / 2), alpha=0.5, linewidths=0)
    ax.set_xlabel("distance of the tool point from the base axis [mm]")
    ax.set_ylabel(label)
    ax.set_title(title)
    out["reach"] = folder / "reach.png"
    fig.savefig(out["reach"], dpi=110)
    plt.close(fig)
    return out
