"""Flow past a rotating cylinder (the paper's Section V.A) as a :class:`~.base.Plant`.

State: the vorticity field, ``field_shape = (rows, cols) = (ny, nx)`` (image height, width;
row 0 is the top of the channel, flow left to right), raveled row-major (C order), in units
of ``U / L``; zero inside the cylinder.  Input: the cylinder's rotation angle ``theta`` [rad],
counter-clockwise positive, moved linearly from the last applied angle to the command over
each sample (as the reference interpolates its planned angles), so the wall turns at
``(theta_k - theta_{k-1}) / dt``.  Time in convective units ``L / U``; ``dt = 0.1``.

Units and scales: ``L`` is the length the Reynolds number is based on - the radius by default,
as the paper's WaterLily code (``nu = U R / Re``, time ``t U / R``); ``length: diameter``
switches both.  At Re = 100 on the radius only the cumulant collision model was stable, so
it is the one used.  The solver is lbmpy (:mod:`.cylinder_lbm`).

Spin-up: from uniform flow, a short rotation pulse breaks the symmetry, then the cylinder rests
for ``spinup`` convective units until the wake sheds periodically.  The resulting populations
are cached under ``cache_dir`` keyed by every setting that changes them, so later plants
(other runs, other processes) start from the file.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .base import PlantConfigError
from .cylinder_lbm import CylinderLBM, FlowDiverged

KEYS = ("grid", "reynolds", "length", "u_lattice", "spinup", "max_rate", "u_max", "cache_dir", "threads")
DT = 0.1  # convective time units per sample (the paper samples 10 per unit)
SPINUP_PULSE = 5.0  # convective units of rotation at the start of the spin-up
SPINUP_PULSE_RATE = 0.5  # rad per convective unit during the pulse
MAX_WALL_MACH = 0.2 * math.sqrt(3.0)  # lattice wall speed limit (Mach 0.2, c_s = 1/sqrt(3))
CACHE_VERSION = 1  # bump when the spin-up procedure changes


class FieldNames(Sequence):
    """``w_<row>_<col>`` for every cell, made on demand (51,200 names need no tuple)."""

    def __init__(self, rows: int, cols: int):
        self.rows, self.cols = rows, cols

    def __len__(self) -> int:
        return self.rows * self.cols

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        if i < 0:
            i += len(self)
        if not 0 <= i < len(self):
            raise IndexError(i)
        return f"w_{i // self.cols}_{i % self.cols}"


def parse_grid(value: Any) -> tuple[int, int]:
    """``"320x160"`` or ``[320, 160]`` -> (nx, ny) cells (width, height)."""
    if isinstance(value, str):
        m = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", value)
        if not m:
            raise PlantConfigError(f"plant.grid must be WIDTHxHEIGHT cells such as '320x160', got {value!r}")
        nx, ny = int(m.group(1)), int(m.group(2))
    else:
        try:
            nx, ny = (int(v) for v in value)
        except (TypeError, ValueError):
            raise PlantConfigError(f"plant.grid must be WIDTHxHEIGHT such as '320x160', got {value!r}") from None
    if ny < 40 or nx < 2 * ny:
        raise PlantConfigError(f"plant.grid {nx}x{ny}: need height >= 40 cells (radius height/8 >= 5) and "
                               f"width >= 2 x height for the wake; e.g. 320x160 or 160x80")
    return nx, ny


def _number(cfg, key, default, lo=None, hi=None) -> float:
    v = cfg.get(key, default)
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise PlantConfigError(f"plant.{key} must be a number, got {v!r}") from None
    if not math.isfinite(v) or (lo is not None and v <= lo) or (hi is not None and v > hi):
        raise PlantConfigError(f"plant.{key} must be in ({lo}, {hi}], got {v!r}")
    return v


class CylinderPlant:
    """Rotating cylinder in a channel; see the module docstring for state, input and units."""

    kind = "cylinder"

    def __init__(self, cfg: Mapping[str, Any] | None = None, seed: int = 0):
        cfg = dict(cfg or {})
        unknown = sorted(set(cfg) - set(KEYS))
        if unknown:
            raise PlantConfigError(f"plant: unknown key(s) {['plant.' + k for k in unknown]} for plant.kind "
                                   f"'cylinder'; known keys: {', '.join('plant.' + k for k in ('kind', *KEYS))}")
        self.nx, self.ny = parse_grid(cfg.get("grid", "320x160"))
        self.reynolds = _number(cfg, "reynolds", 100.0, 0.0, 1e4)
        self.length = str(cfg.get("length", "radius"))
        if self.length not in ("radius", "diameter"):
            raise PlantConfigError(f"plant.length must be 'radius' or 'diameter' (what Re and time are based on), "
                                   f"got {self.length!r}")
        self.spinup = _number(cfg, "spinup", 200.0, 0.0, 1e4)
        self.max_rate = _number(cfg, "max_rate", 4.0, 0.0, 100.0)
        amp = _number(cfg, "u_max", 8 * math.pi, 0.0, 1e6)
        threads = int(cfg.get("threads", 1))
        self.cache_dir = Path(str(cfg.get("cache_dir", "runs/.cache"))).expanduser()
        self.radius = self.ny / 8.0
        self.center = (50.0 / 160.0 * self.ny, self.ny / 2.0)
        self.L = self.radius * (2.0 if self.length == "diameter" else 1.0)  # cells
        # whole lattice steps per sample: the lattice speed is adjusted to make it exact
        u_req = _number(cfg, "u_lattice", 0.04, 0.0, 0.2)
        self.steps_per_sample = max(1, round(DT * self.L / u_req))
        self.u_lattice = DT * self.L / self.steps_per_sample
        self.nu = self.u_lattice * self.L / self.reynolds
        wall = self.max_rate * self.u_lattice * self.radius / self.L
        if wall > MAX_WALL_MACH:
            raise PlantConfigError(f"plant.max_rate {self.max_rate} rad per time unit moves the wall at {wall:.3f} "
                                   f"lattice units (> {MAX_WALL_MACH:.3f}, Mach 0.2): lower it or plant.u_lattice")
        if 3.0 * self.nu + 0.5 < 0.5 + 1e-3:
            raise PlantConfigError(f"plant: lattice viscosity {self.nu:.2e} is too low for grid {self.nx}x{self.ny} "
                                   f"at Re {self.reynolds}: use a finer grid")
        self.dt = DT
        self.field_shape = (self.ny, self.nx)
        self.state_names = FieldNames(*self.field_shape)
        self.control_names = ("theta",)
        self.u_min = np.array([-amp])
        self.u_max = np.array([amp])
        self.u_trim = np.zeros(1)
        self._seed = seed
        self._lbm = CylinderLBM(self.nx, self.ny, self.u_lattice, self.nu, self.radius, self.center,
                                self.cache_dir, threads)
        self._spun_up = self._spinup_state()
        self.reset(seed)
        self.x_trim = self.x.copy()

    # -- the plant ------------------------------------------------------------------------
    def reset(self, seed: int | None = None, theta: float = 0.0) -> np.ndarray:
        """Back to the cached spun-up flow with the body at angle ``theta`` [rad] (the flow sees
        only the angle's rate: a circle turned is the same circle); returns its vorticity (n,)."""
        self._lbm.set_pdfs(self._spun_up)
        self.theta = float(theta)
        self.last_u = np.array([self.theta])
        self.last_clamped = False
        self.x = self.vorticity()
        return self.x.copy()

    def step(self, u) -> np.ndarray:
        """Turn to angle ``u`` (1,) [rad] over one sample (clamped to the limits and the rate
        limit ``max_rate``); returns the vorticity (n,) at the end of the sample."""
        u = np.asarray(u, float).reshape(-1)
        if u.size != 1 or not np.all(np.isfinite(u)):
            raise ValueError(f"command must be 1 finite angle [rad], got {u}")
        target = float(np.clip(u[0], self.u_min[0], self.u_max[0]))
        dmax = self.max_rate * self.dt
        step = target - self.theta
        # the command itself when within the rate limit (theta + (u - theta) may differ from u by an ulp)
        theta = target if abs(step) <= dmax else self.theta + math.copysign(dmax, step)
        self.last_clamped = theta != u[0]
        self._advance((theta - self.theta) / self.dt)
        self.theta = theta
        self.last_u = np.array([theta])
        self.x = self.vorticity()
        return self.x.copy()

    def truth(self):
        return None  # no linear truth for a flow

    def vorticity(self) -> np.ndarray:
        """Vorticity ``dv/dx - du/dy`` [U/L], (n,) = field (ny, nx) raveled, row 0 at the top."""
        v = self._lbm.velocity()
        w = np.gradient(v[..., 1], axis=0) - np.gradient(v[..., 0], axis=1)  # per lattice step
        w *= self.L / self.u_lattice
        w[self._lbm.solid] = 0.0
        field = w.T[::-1]
        if not np.all(np.isfinite(field)):
            raise FlowDiverged(f"the flow solver diverged (non-finite vorticity) on grid {self.nx}x{self.ny} at "
                               f"Re {self.reynolds}: use a finer grid or a lower plant.max_rate")
        return np.ascontiguousarray(field).ravel()

    def snapshot(self) -> tuple[np.ndarray, float]:
        """The flow and angle now, for :meth:`restore` (every method flies from one state)."""
        return self._lbm.get_pdfs(), self.theta

    def restore(self, snap: tuple[np.ndarray, float]) -> np.ndarray:
        pdfs, theta = snap
        self._lbm.set_pdfs(pdfs)
        self.theta = float(theta)
        self.last_u = np.array([self.theta])
        self.x = self.vorticity()
        return self.x.copy()

    # -- internals ------------------------------------------------------------------------
    def _advance(self, rate: float, samples: int = 1) -> None:
        """``samples`` samples with the wall turning at ``rate`` rad per convective unit."""
        self._lbm.set_rate(rate * self.u_lattice / self.L)
        self._lbm.run(self.steps_per_sample * samples)

    def cache_key(self) -> str:
        import lbmpy

        spec = {"grid": [self.nx, self.ny], "re": self.reynolds, "length": self.length,
                "u": self.u_lattice, "spinup": self.spinup, "lbmpy": lbmpy.__version__, "v": CACHE_VERSION}
        return hashlib.sha256(json.dumps(spec, sort_keys=True).encode()).hexdigest()[:16]

    def _spinup_state(self) -> np.ndarray:
        path = self.cache_dir / f"cylinder_spinup_{self.nx}x{self.ny}_{self.cache_key()}.npy"
        if path.exists():
            try:
                return np.load(path, allow_pickle=False)
            except (OSError, ValueError):
                pass  # a truncated file from an interrupted run: spin up again
        self._lbm.set_uniform()
        pulse = min(int(round(SPINUP_PULSE / DT)), int(round(self.spinup / DT)))
        self._advance(SPINUP_PULSE_RATE, pulse)
        self._advance(0.0, int(round(self.spinup / DT)) - pulse)
        self.vorticity()  # raises if it diverged
        pdfs = self._lbm.get_pdfs()
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f"{path.stem}.{os.getpid()}.tmp.npy")
        np.save(tmp, pdfs)
        tmp.replace(path)  # atomic: concurrent runs never read half a file
        return pdfs
