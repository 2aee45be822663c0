"""The lattice-Boltzmann solver behind the cylinder plant: lbmpy (D2Q9, cumulant collision).

lbmpy generates the collision/streaming and boundary kernels symbolically and pystencils
compiles them with the system C compiler, so the first build of a grid takes ~15-20 s and
later builds reuse compiled modules from ``cache_dir`` (never the user's home folder: the
pystencils caches are redirected there for the duration of the build).

Geometry (as the paper's WaterLily setup): a channel of ``nx x ny`` cells, flow from the left
at ``U`` (lattice units per step), a cylinder of radius ``ny / 8`` cells centred at
``x = 50/160 ny``, ``y = ny / 2``.  Inflow and the top/bottom edges hold the free stream
(velocity boundaries, UBB); the right edge is an extrapolation outflow.  The cylinder wall is
a UBB whose per-link velocity is the rigid rotation ``omega x r`` (counter-clockwise positive),
re-evaluated whenever the rate changes.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from pathlib import Path

import numpy as np

from .base import PlantConfigError


class FlowDiverged(RuntimeError):
    """The solver produced non-finite values (too fast a wall or too coarse a grid)."""


@contextlib.contextmanager
def _caches_in(cache_dir: Path):
    """pystencils keeps a joblib cache (``PYSTENCILS_CACHE_DIR``, read at import) and a JIT
    object cache under the XDG cache folder: point both into ``cache_dir`` while building."""
    cache_dir.mkdir(parents=True, exist_ok=True)
    saved = {k: os.environ.get(k) for k in ("PYSTENCILS_CACHE_DIR", "XDG_CACHE_HOME")}
    os.environ.setdefault("PYSTENCILS_CACHE_DIR", str(cache_dir / "pystencils"))
    os.environ["XDG_CACHE_HOME"] = str(cache_dir / "xdg")
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _ieee_kernels() -> None:
    """Make pystencils' default JIT compile with -O3 instead of its -Ofast.

    A module linked with -ffast-math sets the CPU's flush-to-zero and denormals-are-zero flags
    for the whole process when it loads (seen: hypothesis refusing to run in the test process
    after the cylinder tests), which would change the numerics of everything else in a bridge
    or experiment process.  lbmpy builds its boundary and macroscopic kernels with pystencils'
    default JIT, not the step's, so the default itself is replaced (once, process-wide; only
    this plant uses pystencils)."""
    import pystencils.jit as jit
    from pystencils.jit.cpu import CpuJit, GccInfo

    if getattr(jit.CpuJit, "ieee", False):
        return

    class IeeeCpuJit(CpuJit):
        ieee = True

        def __init__(self, compiler_info=None, *args, **kwargs):
            super().__init__(compiler_info or GccInfo(optlevel="3"), *args, **kwargs)

    jit.CpuJit = IeeeCpuJit


def check_compiler() -> None:
    """pystencils compiles C with the system compiler: name what to install if there is none."""
    cc = os.environ.get("CC", "gcc")
    if shutil.which(cc) is None and shutil.which("cc") is None:
        raise PlantConfigError(
            f"plant.kind 'cylinder' needs a C compiler for the lbmpy kernels and found none ({cc!r} not on "
            f"PATH): install gcc (Debian/Ubuntu: apt-get install gcc)"
        )


class CylinderLBM:
    """D2Q9 lattice-Boltzmann flow past a rotating cylinder.

    nx, ny: cells; u_lattice: free-stream speed [lattice units/step]; nu: lattice viscosity;
    radius, center: cylinder geometry [cells]; threads > 1 uses OpenMP in the kernels.
    """

    def __init__(self, nx: int, ny: int, u_lattice: float, nu: float, radius: float,
                 center: tuple[float, float], cache_dir: Path, threads: int = 1):
        check_compiler()
        self.nx, self.ny = int(nx), int(ny)
        self.u = float(u_lattice)
        self.radius = float(radius)
        self.cx, self.cy = map(float, center)
        self._rate = 0.0  # rad per lattice step
        with _caches_in(Path(cache_dir)):
            self._build(nu, threads)
        x, y = np.meshgrid(np.arange(self.nx) + 0.5, np.arange(self.ny) + 0.5, indexing="ij")
        self.solid = (x - self.cx) ** 2 + (y - self.cy) ** 2 < self.radius**2  # (nx, ny)
        self.set_uniform()

    def _build(self, nu: float, threads: int) -> None:
        try:
            from lbmpy import LBMConfig, LBStencil, Method, Stencil
            from lbmpy.boundaries import UBB, ExtrapolationOutflow
            from lbmpy.lbstep import LatticeBoltzmannStep
            from pystencils import CreateKernelConfig, Target
            from pystencils.slicing import slice_from_direction
        except ImportError as exc:
            raise PlantConfigError(f"plant.kind 'cylinder' needs lbmpy and pystencils ({exc}); "
                                   f"install requirements.lock") from None
        omega = 1.0 / (3.0 * nu + 0.5)
        config = LBMConfig(stencil=LBStencil(Stencil.D2Q9), method=Method.CUMULANT,
                           relaxation_rate=omega, compressible=True)
        _ieee_kernels()
        kernel = CreateKernelConfig(target=Target.CPU)
        if threads > 1:
            kernel.cpu.openmp.enable = True
            kernel.cpu.openmp.num_threads = int(threads)
        try:
            step = LatticeBoltzmannStep(domain_size=(self.nx, self.ny), periodicity=(False, False),
                                        lbm_config=config, config=kernel, name="cylinder")
        except Exception as exc:  # the JIT reports compiler failures as assorted errors
            raise PlantConfigError(f"plant.kind 'cylinder': building the lbmpy kernels failed ({exc}); "
                                   f"is a working C compiler installed (apt-get install gcc)?") from exc
        bh = step.boundary_handling
        free = UBB((self.u, 0.0), name="freestream")
        for side in ("N", "S", "W"):
            bh.set_boundary(free, slice_from_direction(side, 2))
        bh.set_boundary(ExtrapolationOutflow((1, 0), step.method), slice_from_direction("E", 2))

        # The wall's per-link velocity is rate * (-ry, rx) at each link's midpoint (on the wall
        # to half a cell); the callback fills the unit-rate pattern once, set_rate scales it.
        def unit_rotation(boundary_data, **_):
            boundary_data["vel_0"] = -(boundary_data.link_positions(1) - self.cy)
            boundary_data["vel_1"] = boundary_data.link_positions(0) - self.cx

        cx, cy, r2 = self.cx, self.cy, self.radius**2
        self._wall = UBB(unit_rotation, dim=2, name="cylinder")
        bh.set_boundary(self._wall, mask_callback=lambda x, y: (x - cx) ** 2 + (y - cy) ** 2 < r2)
        bh.prepare()
        self.omega = omega
        self._step = step
        self._bh = bh
        self._index_lists = [b[bh._index_array_name].boundary_object_to_index_list
                             for b in step.data_handling.iterate(ghost_layers=True)]
        wall = [lists[self._wall] for lists in self._index_lists if self._wall in lists]
        self._wall_index = wall[0]
        self._wall_unit = (wall[0]["vel_0"].copy(), wall[0]["vel_1"].copy())
        self._vel = step.data_handling.cpu_arrays[step.velocity_data_name]
        self._rho = step.data_handling.cpu_arrays[step.density_data_name]

    def set_uniform(self) -> None:
        """Uniform free stream everywhere (a start from rest sends pressure waves through)."""
        self._vel[..., 0] = self.u
        self._vel[..., 1] = 0.0
        self._rho[...] = 1.0
        self._step.set_pdf_fields_from_macroscopic_values()
        self.set_rate(0.0)

    def set_rate(self, rate: float) -> None:
        """Wall angular rate [rad per lattice step], counter-clockwise positive.  Written into
        the wall's link data directly: re-running the boundary initialisation would also reset
        the outflow's stored populations every sample."""
        self._rate = float(rate)
        self._wall_index["vel_0"] = self._rate * self._wall_unit[0]
        self._wall_index["vel_1"] = self._rate * self._wall_unit[1]

    def run(self, steps: int) -> None:
        self._step.run(int(steps))

    def velocity(self) -> np.ndarray:
        """(nx, ny, 2) lattice velocity; the solid cells carry no flow and read 0."""
        v = self._vel[1:-1, 1:-1].copy()
        v[self.solid] = 0.0
        return v

    def _pdfs(self) -> np.ndarray:
        # looked up each time: the time loop swaps the source and temporary arrays
        return self._step.data_handling.cpu_arrays[self._step.pdf_array_name]

    def get_pdfs(self) -> np.ndarray:
        """Everything the next steps depend on, as one array: the populations (with ghost
        layers) followed by the outflow boundary's stored populations."""
        parts = [self._pdfs().ravel()]
        for lists in self._index_lists:
            for obj, idx in lists.items():
                if obj is not self._wall and idx.dtype.names:
                    parts += [idx[f].astype(float) for f in idx.dtype.names if f not in ("x", "y", "dir")]
        return np.concatenate(parts)

    def set_pdfs(self, state: np.ndarray) -> None:
        pdfs = self._pdfs()
        if state.size < pdfs.size:
            raise ValueError(f"saved flow has {state.size} values, the solver needs at least {pdfs.size}")
        pdfs[...] = state[:pdfs.size].reshape(pdfs.shape)
        i = pdfs.size
        for lists in self._index_lists:
            for obj, idx in lists.items():
                if obj is not self._wall and idx.dtype.names:
                    for f in idx.dtype.names:
                        if f not in ("x", "y", "dir"):
                            idx[f] = state[i:i + idx.size]
                            i += idx.size
        if i != state.size:
            raise ValueError(f"saved flow has {state.size} values, the solver {i}: another grid or boundary setup")
        self._step.post_run()  # macroscopic fields from the restored populations
