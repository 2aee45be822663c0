"""Read identification data files: NPZ arrays or CSV with a header row."""

from __future__ import annotations

import csv
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .checks import DataError


@dataclass
class Dataset:
    """Samples in data units.  Consecutive: X (n x (k+1)) states, U (m x k) inputs held between
    them, Xnext None.  Paired (from a bag or the identifier's save, gaps allowed): X, U, Xnext
    (n|m x k), sample t being ``(X[:, t], U[:, t]) -> Xnext[:, t]``.  Names, dt [s]."""

    X: np.ndarray
    U: np.ndarray
    state_names: list[str]
    control_names: list[str]
    dt: float | None = None
    Xnext: np.ndarray | None = None

    @property
    def last_state(self) -> np.ndarray:
        """The newest state (n,): where a plan after these data starts."""
        return (self.X if self.Xnext is None else self.Xnext)[:, -1]


def load_dataset(path: str | Path, states: Sequence[str] | None = None,
                 controls: Sequence[str] | None = None) -> Dataset:
    """Load ``.npz`` (arrays X, U, optional Xnext, state_names, control_names, dt) or ``.csv``.

    CSV: one row per sample, a header naming columns; ``states``/``controls`` select columns;
    the last row's controls are unused (no next state follows them).  A ``time`` or ``t``
    column, if present, gives dt (its median step).
    """
    path = Path(path)
    if not path.exists():
        raise DataError(f"no such file: {path}")
    suffix = path.suffix.lower()
    if suffix == ".npz":
        return _load_npz(path)
    if suffix == ".csv":
        if not states or not controls:
            raise DataError("CSV data needs --states a,b,... and --controls c,d,... (column names)")
        return _load_csv(path, list(states), list(controls))
    raise DataError(f"unsupported data file {path.name}: use .npz (arrays X, U) or .csv")


def _load_npz(path: Path) -> Dataset:
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as exc:
        raise DataError(f"cannot read {path}: {exc}") from exc
    with data:
        missing = [k for k in ("X", "U") if k not in data.files]
        if missing:
            raise DataError(f"{path.name} lacks array(s) {', '.join(missing)} (has {', '.join(data.files)})")
        X = np.atleast_2d(np.asarray(data["X"], float))
        U = np.atleast_2d(np.asarray(data["U"], float))
        sn = ([str(s) for s in data["state_names"]] if "state_names" in data.files
              else [f"x{i}" for i in range(X.shape[0])])
        cn = ([str(s) for s in data["control_names"]] if "control_names" in data.files
              else [f"u{j}" for j in range(U.shape[0])])
        dt = float(data["dt"]) if "dt" in data.files else None
        Xn = np.atleast_2d(np.asarray(data["Xnext"], float)) if "Xnext" in data.files else None
    if len(sn) != X.shape[0] or len(cn) != U.shape[0]:
        raise DataError(f"{path.name}: {len(sn)} state names for {X.shape[0]} rows of X, "
                        f"{len(cn)} control names for {U.shape[0]} rows of U")
    return Dataset(X, U, sn, cn, dt, Xn)


def _load_csv(path: Path, states: list[str], controls: list[str]) -> Dataset:
    with path.open(newline="") as f:
        reader = csv.reader(f)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise DataError(f"{path.name} is empty") from None
        rows = [r for r in reader if r and any(c.strip() for c in r)]
    missing = [c for c in states + controls if c not in header]
    if missing:
        raise DataError(f"{path.name} has no column(s) {', '.join(missing)}; columns: {', '.join(header)}")
    cols = [header.index(c) for c in states + controls]
    values = np.full((len(rows), len(cols)), np.nan)
    for i, r in enumerate(rows):
        for j, c in enumerate(cols):
            try:
                values[i, j] = float(r[c])
            except (ValueError, IndexError):
                raise DataError(f"{path.name} line {i + 2}: column '{header[c]}' is not a number "
                                f"({r[c] if c < len(r) else 'missing'!r})") from None
    n = len(states)
    X = values[:, :n].T
    U = values[:-1, n:].T
    dt = None
    for tname in ("time", "t", "timestamp"):
        if tname in header:
            t = np.array([float(r[header.index(tname)]) for r in rows])
            if t.size > 1:
                dt = float(np.median(np.diff(t)))
            break
    return Dataset(X, U, states, controls, dt)
