"""Two-level designs in coded units (−1 low, +1 high, 0 centre) and their decoding to physical levels.

Row order matters when a design is read beside a paper's table, and libraries disagree on it
(pyDOE's ``ff2n`` varies the *last* column fastest). armtol's designs are in standard (Yates)
order: the first factor alternates fastest, the second every two runs, and so on; the tests assert it.
"""

from __future__ import annotations

import dataclasses
import itertools
import string

import numpy as np
import pydoe

from kin._checks import count


def _check_k(k, minimum: int = 1, maximum: int = 26) -> int:
    return count("k", k, minimum, maximum, what="an integer number of factors")


def full_factorial(k: int) -> np.ndarray:
    """``(2^k, k)`` two-level full factorial, coded ±1, Yates order (first column alternates fastest)."""
    k = _check_k(k, maximum=20)
    return np.ascontiguousarray(pydoe.ff2n(k)[:, ::-1])


@dataclasses.dataclass(frozen=True)
class FractionalFactorial:
    """A regular 2^(k−p) fraction.

    Attributes:
        design: ``(2^(k−p), k)`` coded ±1; the base factors in Yates order.
        generator: the generator string in pyDOE's syntax, e.g. ``"a b c abc"`` (D = ABC).
        letters: the factor letters, one per column (``a``, ``b``, ...).
        words: the defining relation (every word of the group I = ..., with its sign).
        resolution: the length of the shortest word (III, IV, V as 3, 4, 5).
    """

    design: np.ndarray
    generator: str
    letters: tuple[str, ...]
    words: tuple[str, ...]
    resolution: int

    def __array__(self, dtype=None, copy=None):
        return self.design if dtype is None else self.design.astype(dtype)

    def aliases(self, max_order: int = 2) -> dict[str, list[str]]:
        """Every effect up to ``max_order`` letters mapped to the effects it is confounded with."""
        group = [(frozenset(w.lstrip("-")), -1 if w.startswith("-") else 1) for w in self.words]
        out: dict[str, list[str]] = {}
        for order in range(1, max_order + 1):
            for combo in itertools.combinations(self.letters, order):
                e = frozenset(combo)
                al = []
                for w, sign in group:
                    other = "".join(sorted(e ^ w))
                    al.append(("-" if sign < 0 else "") + other)
                out["".join(combo)] = sorted(al, key=lambda s: (len(s.lstrip("-")), s))
        return out


def fractional_factorial(generator: str) -> FractionalFactorial:
    """A 2^(k−p) fraction from a generator string (pyDOE syntax).

    Each space-separated token is a column: a single letter is a base factor, a product of base
    letters (optionally with a leading ``-``) is a generated factor. ``"a b c abc"`` is the
    2^(4−1) design with D = ABC (I = ABCD, resolution IV). Column j is named by the j-th letter
    of the alphabet whatever its token.
    """
    if not isinstance(generator, str) or not generator.split():
        raise ValueError(f"generator: expected a string such as 'a b c abc', got {generator!r}")
    tokens = generator.lower().split()
    letters = tuple(string.ascii_lowercase[: len(tokens)])
    base = [t for t in tokens if len(t) == 1 and t.isalpha()]
    if len(set(base)) != len(base):
        raise ValueError(f"generator: base factor repeated in {generator!r}")
    words = []
    base_pos = {}
    for j, t in enumerate(tokens):
        sign = -1 if t.startswith("-") else 1
        body = t.lstrip("-+")
        if not body.isalpha() or len(set(body)) != len(body):
            raise ValueError(f"generator: bad token {t!r} in {generator!r}")
        if len(body) == 1 and sign == 1 and body not in base_pos:
            base_pos[body] = letters[j]
            continue
        unknown = set(body) - set(base)
        if unknown:
            raise ValueError(f"generator: {t!r} uses {sorted(unknown)}, which are not base factors")
        words.append((frozenset(base_pos[c] for c in body) | {letters[j]}, sign))
    # the defining-relation group: all products of the generator words
    group = {}
    for r in range(1, len(words) + 1):
        for combo in itertools.combinations(words, r):
            w: frozenset = frozenset()
            sign = 1
            for word, s in combo:
                w = w ^ word
                sign *= s
            group[w] = sign
    rendered = tuple(
        sorted((("-" if s < 0 else "") + "".join(sorted(w)) for w, s in group.items()), key=lambda x: (len(x.lstrip("-")), x))
    )
    H = pydoe.fracfact(generator)
    # pyDOE varies the last base factor fastest: reorder rows to Yates order on the base factors
    base_cols = [letters.index(base_pos[c]) for c in base]
    key = sum(((H[:, c] > 0).astype(int) << i) for i, c in enumerate(base_cols))
    H = np.ascontiguousarray(H[np.argsort(key, kind="stable")])
    resolution = min((len(w) for w in group), default=0)
    return FractionalFactorial(design=H, generator=generator, letters=letters, words=rendered, resolution=resolution)


def plackett_burman(k: int) -> np.ndarray:
    """Plackett–Burman screening design for ``k`` factors: ``(N, k)`` coded ±1, N a multiple of 4 > k.

    Main effects are orthogonal; two-factor interactions are partially aliased with them, so use it
    to screen many factors (all 4n tolerances of an n-joint arm), then study the few that matter.
    """
    k = _check_k(k, minimum=2, maximum=200)
    return np.ascontiguousarray(pydoe.pbdesign(k)[:, :k])


def add_center_points(design, n_center: int) -> np.ndarray:
    """The design with ``n_center`` centre runs (all factors at 0) appended."""
    D = check_design(design)
    n_center = count("n_center", n_center, 0)
    return np.vstack([D, np.zeros((n_center, D.shape[1]))])


def replicate(design, n_replicates: int) -> np.ndarray:
    """The design repeated ``n_replicates`` times (whole blocks, in order)."""
    D = check_design(design)
    return np.vstack([D] * count("n_replicates", n_replicates))


def check_design(design) -> np.ndarray:
    """A design as a finite ``(runs, k)`` float array in coded units within [−1, 1]."""
    try:
        D = np.asarray(design, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"design: expected a (runs, factors) array of coded levels, got {design!r}") from exc
    if D.ndim != 2 or D.shape[0] == 0 or D.shape[1] == 0:
        raise ValueError(f"design: expected a (runs, factors) array, got shape {D.shape}")
    if not np.isfinite(D).all():
        raise ValueError("design: must be finite")
    if np.abs(D).max() > 1 + 1e-12:
        raise ValueError("design: coded levels must lie in [-1, 1] (decode physical levels with doe.encode)")
    return D


def decode(design, low, high) -> np.ndarray:
    """Physical levels of a coded design: ``x = (low + high)/2 + coded · (high − low)/2``."""
    D = check_design(design)
    lo, hi = np.broadcast_arrays(np.asarray(low, dtype=float), np.asarray(high, dtype=float))
    if lo.shape != (D.shape[1],):
        raise ValueError(f"low/high: expected {D.shape[1]} values, got shape {lo.shape}")
    return (lo + hi) / 2 + D * (hi - lo) / 2


def encode(x, low, high) -> np.ndarray:
    """Coded levels of physical values (inverse of :func:`decode`)."""
    X = np.asarray(x, dtype=float)
    lo, hi = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    if np.any(hi == lo):
        raise ValueError("low/high: every factor needs two different levels")
    return (X - (lo + hi) / 2) / ((hi - lo) / 2)
