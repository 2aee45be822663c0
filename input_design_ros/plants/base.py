"""The small interface every plant offers to the epoch loop, the experiments and the nodes."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


class PlantConfigError(ValueError):
    """A plant config that cannot work; the message names the field and the fix.

    Every plant's config error derives from it (e.g. ``JSBSimConfigError``), so one ``except``
    catches them all; a ``ValueError`` so command-line tools report it as one line.
    """


@runtime_checkable
class Plant(Protocol):
    """A discrete-time plant sampled every ``dt`` seconds.

    Conventions (shared by the linear plant, JSBSim aircraft and the flow case):

    - ``state_names`` (n,) and ``control_names`` (m,) name the vectors, SI units.
    - ``x_trim`` (n,) is the measured state at the operating point; ``u_trim`` (m,) is zero for
      plants whose inputs are commands *on top of* trim (JSBSim), so ``u`` is a deviation.
    - ``u_min`` / ``u_max`` (m,) are the hard command limits in the same units as ``u``; ``step``
      clamps to them (and reports via ``last_clamped``) so no command ever leaves its limits.
    - ``reset(seed)`` returns the first measured state (n,), absolute (not a deviation).
    - ``step(u)`` holds ``u`` (m,) for ``dt`` seconds and returns the next measured state (n,).
    """

    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    dt: float
    x_trim: np.ndarray
    u_trim: np.ndarray
    u_min: np.ndarray
    u_max: np.ndarray

    def reset(self, seed: int | None = None) -> np.ndarray: ...

    def step(self, u: np.ndarray) -> np.ndarray: ...
