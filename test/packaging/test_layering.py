"""The package's layering: imports point only down the layers of the map in
``input_design_ros/__init__.py``, and the numerical core knows nothing of ROS: only nodes/
imports rclpy or message packages at module level (the bag's typed helpers and the CLI commands
that start nodes do so inside the functions that need them)."""

import ast
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "input_design_ros"
ROS_MODULES = {"rclpy", "std_msgs", "sensor_msgs", "nav_msgs", "trajectory_msgs", "diagnostic_msgs",
               "rosgraph_msgs", "std_srvs", "builtin_interfaces", "geometry_msgs", "rcl_interfaces"}
LAZY_ALLOWED = ("bag/", "cli/demo.py", "cli/bag.py")
# The layers from the bottom; a module may import from its own layer and the ones below it.
# Within one subpackage anything goes; input_design_ros/__init__.py (only __version__) is for all.
LAYERS = ({"parameters"}, {"identification", "plants"}, {"design"}, {"loop"}, {"config"}, {"bag"}, {"nodes"},
          {"experiments"}, {"reports"}, {"cli"})
LEVEL = {part: level for level, parts in enumerate(LAYERS) for part in parts}
# One module of each subpackage and top-level module below nodes/, and the demo's node list.
CORE = ("input_design_ros.parameters", "input_design_ros.identification.least_squares",
        "input_design_ros.identification.pairing", "input_design_ros.identification.streaming_dmdc",
        "input_design_ros.plants.factory", "input_design_ros.design.planner", "input_design_ros.loop.session",
        "input_design_ros.loop.streaming", "input_design_ros.loop.command_gate", "input_design_ros.config",
        "input_design_ros.bag", "input_design_ros.bag.samples", "input_design_ros.nodes.demo_graph",
        "input_design_ros.experiments.scenarios", "input_design_ros.experiments.cylinder",
        "input_design_ros.experiments.cluster", "input_design_ros.reports.experiments",
        "input_design_ros.reports.cylinder", "input_design_ros.reports.bag", "input_design_ros.cli.main")


def imports(path: Path, top_level_only: bool):
    tree = ast.parse(path.read_text())
    nodes = tree.body if top_level_only else ast.walk(tree)
    for node in nodes:
        if isinstance(node, ast.Import):
            yield from (a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.module.split(".")[0]


def test_only_nodes_import_ros():
    offenders = []
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel.startswith("nodes/"):
            continue
        lazy_ok = rel.startswith(LAZY_ALLOWED)
        found = set(imports(path, top_level_only=lazy_ok)) & ROS_MODULES
        if found:
            offenders.append(f"{rel}: {sorted(found)}")
    assert not offenders, "ROS imported outside nodes/: " + "; ".join(offenders)


def test_the_core_imports_without_ros():
    code = ("import sys\n"
            f"import {', '.join(CORE)}\n"
            f"bad = sorted(m for m in sys.modules if m.split('.')[0] in {ROS_MODULES!r})\n"
            "print(bad)\nsys.exit(1 if bad else 0)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          env={"PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stdout + done.stderr


def _is_module(dotted: str) -> bool:
    path = PACKAGE.parent.joinpath(*dotted.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def _package_imports(path: Path):
    """(line, imported module) for every import in one file, at any depth (imports inside
    functions included), relative imports resolved to absolute names; ``from pkg import name``
    also gives ``pkg.name`` when that is a module."""
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    is_init = rel.name == "__init__"
    parts = rel.parts[:-1] if is_init else rel.parts  # the module's dotted name
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: a package's __init__ is its own level-1 package
                package = parts[: len(parts) - node.level + (1 if is_init else 0)]
                base = ".".join(package + ((node.module,) if node.module else ()))
            else:
                base = node.module
            yield node.lineno, base
            for alias in node.names:
                if _is_module(f"{base}.{alias.name}"):
                    yield node.lineno, f"{base}.{alias.name}"


def _layer_part(module: str) -> str | None:
    """The subpackage or top-level module of input_design_ros a dotted name is in; None for
    the package itself (its __init__) and for anything outside the package."""
    names = module.split(".")
    if names[0] != "input_design_ros" or len(names) == 1:
        return None
    return names[1]


def test_no_module_imports_from_a_layer_above_its_own():
    unplaced, upward = [], []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE)
        if rel.as_posix() == "__init__.py":
            continue
        own = rel.parts[0] if len(rel.parts) > 1 else rel.stem
        if own not in LEVEL:
            unplaced.append(rel.as_posix())
            continue
        for line, module in _package_imports(path):
            part = _layer_part(module)
            if part is None or part == own:
                continue
            if part not in LEVEL:
                unplaced.append(f"{module} (imported by {rel.as_posix()}:{line})")
            elif LEVEL[part] > LEVEL[own]:
                upward.append(f"{rel.as_posix()}:{line} imports {module} ({own} is below {part})")
    assert not unplaced, "modules in no layer of LAYERS: " + "; ".join(sorted(set(unplaced)))
    assert not upward, "imports pointing up the layers: " + "; ".join(upward)
