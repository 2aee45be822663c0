"""The coarse (``experiment cylinder --quick``) cylinder plant, built once per test session.

Building it compiles the lbmpy kernels and spins the wake up (seconds), so the plant tests and
the quick experiment share one: the plant's spin-up cache lies in ``WORKDIR/runs/.cache``,
where the experiment, run from ``WORKDIR``, finds it.
"""

from __future__ import annotations

from input_design_ros.reports.cylinder import QUICK

GRID = {k[len("plant."):]: v for k, v in QUICK.items() if k.startswith("plant.")}
_BUILT: dict = {}


def quick_cylinder(tmp_path_factory):
    """(plant, workdir): the --quick grid's plant with its spin-up cached under workdir."""
    if not _BUILT:
        from input_design_ros.plants.factory import make_plant

        workdir = tmp_path_factory.mktemp("cylinder")
        _BUILT["plant"] = make_plant({"kind": "cylinder", **GRID, "cache_dir": str(workdir / "runs" / ".cache")})
        _BUILT["workdir"] = workdir
    return _BUILT["plant"], _BUILT["workdir"]
