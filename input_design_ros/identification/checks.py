"""Checks of identification data: finite values, consistent shapes, and enough rank.

Every fit in :mod:`~input_design_ros.identification.checks` runs these first, so bad data (NaN/inf,
mismatched shapes, fewer samples than regressors, constant or linearly dependent signals) is a
:class:`DataError` whose message names the signal and the fix, never a silent NaN.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

# Singular values of Z below this fraction of the largest make Z Z^T numerically singular:
# (1e-8)^2 = 1e-16 is at the edge of float64 for the Gram matrix.
RANK_RTOL = 1e-8


class DataError(ValueError):
    """Identification data that cannot give a trustworthy fit; the message names the problem."""


def default_names(names: Sequence[str] | None, prefix: str, count: int) -> list[str]:
    """``names`` as a list of ``count`` strings, or ``prefix0 .. prefix{count-1}`` when None."""
    if names is None:
        return [f"{prefix}{i}" for i in range(count)]
    names = [str(s) for s in names]
    if len(names) != count:
        raise DataError(f"{len(names)} {prefix} names given for {count} {prefix} signals")
    return names


def check_finite(name: str, array: np.ndarray, signal_names: Sequence[str] | None = None) -> None:
    """Raise :class:`DataError` naming the first signals (rows) and sample holding NaN/inf."""
    bad = ~np.isfinite(array)
    if not bad.any():
        return
    if array.ndim == 1:
        idx = np.flatnonzero(bad)
        label = signal_names[idx[0]] if signal_names is not None else f"entry {idx[0]}"
        raise DataError(f"{name} contains NaN/inf ({bad.sum()} values, first: {label})")
    rows = np.flatnonzero(bad.any(axis=1))
    labels = [signal_names[r] if signal_names is not None else f"row {r}" for r in rows[:5]]
    col = int(np.flatnonzero(bad[rows[0]])[0])
    raise DataError(
        f"{name} contains NaN/inf in {', '.join(labels)} (first at sample {col}; "
        f"{int(bad.sum())} values in all)"
    )


def split_snapshots(
    X: np.ndarray, U: np.ndarray, Xnext: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return ``(X, U, X')`` from snapshot data, validated.

    ``X`` is either n x (k+1) consecutive states (``Xnext`` omitted: ``X' = X[:, 1:]``) or
    n x k with ``Xnext`` n x k given.  ``U`` is m x k, ``u_t`` held from sample t to t+1.
    """
    X = np.asarray(X, dtype=float)
    U = np.asarray(U, dtype=float)
    if X.ndim != 2 or U.ndim != 2:
        raise DataError(f"X and U must be 2-D (signals x samples); got X{X.shape}, U{U.shape}")
    if Xnext is None:
        if X.shape[1] != U.shape[1] + 1:
            raise DataError(
                f"X must hold one more sample than U (k+1 states for k inputs): "
                f"X has {X.shape[1]} samples, U has {U.shape[1]}"
            )
        return X[:, :-1], U, X[:, 1:]
    Xnext = np.asarray(Xnext, dtype=float)
    if Xnext.shape != X.shape or X.shape[1] != U.shape[1]:
        raise DataError(f"shapes disagree: X{X.shape}, U{U.shape}, X'{Xnext.shape}")
    return X, U, Xnext


def rank_report(
    gram: np.ndarray,
    names: Sequence[str],
    samples: int,
    zsum: np.ndarray | None = None,
    rtol: float = RANK_RTOL,
) -> str | None:
    """Explain why the data ``Z`` (``gram = Z Z^T``, row sums ``zsum``) cannot give a fit.

    Names identically zero signals, constant signals (their effect is indistinguishable from
    an offset the model does not have, so the issue is excitation even when Z is full rank),
    and linearly dependent groups.  Returns None when the data are fine.
    """
    d = gram.shape[0]
    diag = np.diag(gram)
    zero = [names[i] for i in range(d) if diag[i] <= 0.0]
    constant = []
    if zsum is not None and samples > 1:
        mean = zsum / samples
        var = diag / samples - mean**2
        constant = [
            f"{names[i]} (= {mean[i]:.6g})"
            for i in range(d)
            if diag[i] > 0.0 and var[i] <= 1e-12 * mean[i] ** 2
        ]
    # Rank and dependencies of the signals that are not identically zero: each zero signal is an
    # exact null direction of its own, and eigh mixes those into the others' (the same eigenvalue
    # 0), which named one dependency twice, as a single signal, or not at all.
    live = np.flatnonzero(diag > 0.0)
    null = np.zeros(0, dtype=bool)
    if live.size:
        s, w, V, null = _null_directions(gram[np.ix_(live, live)], rtol)
    rank = int(live.size - null.sum())
    if rank == d and not zero and not constant:
        return None
    parts = [f"rank-deficient data: Z = [X; U] has rank {rank} of {d} over {samples:g} samples"]
    if rank == d:
        parts[0] = f"degenerate data over {samples:g} samples"
    if zero:
        parts.append("identically zero: " + ", ".join(zero))
    if constant:
        parts.append("constant: " + ", ".join(constant))
    for j in np.flatnonzero(null):
        v = V[:, j] / s
        v = v / np.max(np.abs(v))
        involved = [names[live[i]] for i in np.flatnonzero(np.abs(v) > 0.05)]
        if len(involved) == 1:
            parts.append(f"{involved[0]} carries no independent information")
        else:
            parts.append("linearly dependent: " + ", ".join(involved))
    parts.append("excite every input with a varying signal")
    return "; ".join(parts)


def _null_directions(gram: np.ndarray, rtol: float = RANK_RTOL):
    """Scale to unit diagonal (so the test is about collinearity, not units), then find the
    eigen-directions below d rtol^2 of the largest (a singular value of the unit-diagonal Z
    below sqrt(d) rtol of the largest; the sqrt(d) grows the tolerance with the number of
    signals, as the usual max(shape) eps rule does): (scale, eigenvalues, vectors, null mask)."""
    diag = np.diag(gram)
    s = np.sqrt(np.where(diag > 0, diag, 1.0))
    corr = gram / np.outer(s, s)
    w, V = np.linalg.eigh(corr)
    null = w < (rtol**2) * max(w[-1], 1e-300) * gram.shape[0]
    return s, w, V, null


def numerical_rank(gram: np.ndarray, rtol: float = RANK_RTOL) -> int:
    """Rank of ``Z Z^T`` (d x d) as the fit sees it: directions below ``sqrt(d) rtol`` of the
    largest singular value of the unit-diagonal Z, and identically zero signals, do not count."""
    gram = np.asarray(gram, float)
    if gram.size == 0:
        return 0
    _, _, _, null = _null_directions(gram, rtol)
    zero = int(np.sum(np.diag(gram) <= 0.0))
    return int(max(0, gram.shape[0] - max(int(null.sum()), zero)))

