"""The numerical core knows nothing of ROS: only nodes/ imports rclpy or message packages at
module level (the bag's typed helpers and the CLI commands that start nodes do so inside the
functions that need them)."""

import ast
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "input_design_ros"
ROS_MODULES = {"rclpy", "std_msgs", "sensor_msgs", "nav_msgs", "trajectory_msgs", "diagnostic_msgs",
               "rosgraph_msgs", "std_srvs", "builtin_interfaces", "geometry_msgs", "rcl_interfaces"}
LAZY_ALLOWED = ("bag/", "commands_demo.py", "commands_bag.py")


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
            "import input_design_ros.session, input_design_ros.pairing, input_design_ros.streaming, "
            "input_design_ros.command_gate, input_design_ros.config, input_design_ros.cli, "
            "input_design_ros.experiments, input_design_ros.bag, input_design_ros.report_bag, "
            "input_design_ros.plants.factory\n"
            f"bad = sorted(m for m in sys.modules if m.split('.')[0] in {ROS_MODULES!r})\n"
            "print(bad)\nsys.exit(1 if bad else 0)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          env={"PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stdout + done.stderr
