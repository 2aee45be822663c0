"""The install layout `colcon build` produces, and `ros2 run` relies on.

There is no colcon or ros2cli on PyPI, so this test does what they do, with the setuptools
pinned in requirements.lock (the version Ubuntu 24.04 ships for Jazzy):

- `colcon build`: colcon-ros's ament_python task hands over to colcon-core's Python build
  task, which first creates PREFIX/lib/pythonX.Y/site-packages, puts it on PYTHONPATH, and
  runs from the package's source directory
      python setup.py egg_info --egg-base BUILD \\
          build --build-base BUILD/build \\
          install --prefix PREFIX --record BUILD/install.log --single-version-externally-managed
  (`--install-layout deb` is added only for a Debian system Python's dist-packages).
- `colcon build --symlink-install`: it symlinks setup.py, setup.cfg, the top-level packages
  and every data_files source into BUILD, then runs from BUILD
      python setup.py develop --prefix PREFIX --editable --build-directory BUILD/build \\
          --no-deps install_data --install-dir PREFIX
  and its environment hook later prepends BUILD to PYTHONPATH.
- `ros2 run PKG EXE`: ament_index_python finds PREFIX in AMENT_PREFIX_PATH by the marker
  PREFIX/share/ament_index/resource_index/packages/PKG; ros2run then walks PREFIX/lib/PKG/
  for files with the executable bit and executes the one named EXE directly.

The executables are the console_scripts setup.py declares, read as colcon reads setup.py,
so a new node is covered without editing this file.
"""

from __future__ import annotations

import importlib.metadata as md
import json
import os
import re
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory

import input_design_ros

PACKAGE = "input_design_ros"
ROOT = Path(__file__).resolve().parents[2]
SOURCE = ROOT  # the package's source directory, where colcon runs setup.py
MODES = ("install", "symlink-install")


def _setup_py_data() -> dict:
    """What setup.py declares, evaluated like colcon's get_setup_data (nothing installed)."""
    code = (
        "import json, setuptools\n"
        "from distutils.core import run_setup\n"
        "dist = run_setup('setup.py', stop_after='init')\n"
        "print(json.dumps({'console_scripts': (dist.entry_points or {}).get('console_scripts', []),\n"
        "                  'packages': dist.packages or [],\n"
        "                  'data_files': dist.data_files or []}))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=SOURCE, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, f"evaluating setup.py failed:\n{out.stderr}"
    return json.loads(out.stdout.strip().splitlines()[-1])


def _console_scripts(data: dict) -> dict[str, str]:
    """name -> 'module:function' of every console script in setup.py's data."""
    scripts = {}
    for spec in data["console_scripts"]:
        name, _, target = spec.partition("=")
        scripts[name.strip()] = target.strip()
    return scripts


SETUP_PY = _setup_py_data()
EXECUTABLES = _console_scripts(SETUP_PY)


def _python_lib(prefix: Path) -> Path:
    """PREFIX/lib/pythonX.Y/site-packages for this interpreter (what colcon computes)."""
    return Path(sysconfig.get_path("purelib", vars={"base": str(prefix), "platbase": str(prefix)}))


def _run_setup_py(args: list[str], cwd: Path, python_lib: Path) -> None:
    env = {**os.environ,
           "PYTHONPATH": os.pathsep.join(filter(None, [str(python_lib), os.environ.get("PYTHONPATH")])),
           "PYTHONWARNINGS": "ignore"}  # setuptools' deprecation banners for setup.py commands
    cmd = [sys.executable, "setup.py", *args]
    done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, (
        f'`{" ".join(cmd)}` in {cwd} failed ({done.returncode}):\n'
        f'{done.stdout[-4000:]}\n{done.stderr[-4000:]}')


def _symlink_into_build(build: Path) -> None:
    """colcon's _symlinks_in_build: setup.py, setup.cfg, top-level packages, data sources."""
    items = ["setup.py"]
    if (SOURCE / "setup.cfg").exists():
        items.append("setup.cfg")
    items += [p for p in SETUP_PY["packages"] if "." not in p]
    items += [src for _, sources in SETUP_PY["data_files"] for src in sources]
    for item in items:
        dst = build / item
        dst.parent.mkdir(parents=True, exist_ok=True)
        if not dst.exists():
            dst.symlink_to(SOURCE / item)


@pytest.fixture(scope="module", params=MODES)
def colcon(request, tmp_path_factory):
    """The package built into a scratch workspace the way `colcon build [--symlink-install]` does.

    Returns prefix, build directory and the PYTHONPATH `source install/setup.bash` would set.
    """
    mode = request.param
    root = tmp_path_factory.mktemp(mode)
    build, prefix = root / "build" / PACKAGE, root / "install" / PACKAGE
    python_lib = _python_lib(prefix)
    python_lib.mkdir(parents=True)
    build.mkdir(parents=True)
    if mode == "install":
        _run_setup_py(["egg_info", "--egg-base", os.path.relpath(build, SOURCE),
                       "build", "--build-base", str(build / "build"),
                       "install", "--prefix", str(prefix), "--record", str(build / "install.log"),
                       "--single-version-externally-managed"], SOURCE, python_lib)
        pythonpath = [python_lib]
        # colcon-core's build task uses the record to undo an install: all inside the prefix
        recorded = (build / "install.log").read_text().splitlines()
        outside = [p for p in recorded if not p.startswith(str(prefix) + os.sep)]
        assert not outside, f"files installed outside the prefix: {outside}"
    else:
        _symlink_into_build(build)
        _run_setup_py(["develop", "--prefix", str(prefix), "--editable",
                       "--build-directory", str(build / "build"), "--no-deps",
                       "install_data", "--install-dir", str(prefix)], build, python_lib)
        pythonpath = [build, python_lib]
    return {"mode": mode, "prefix": prefix, "build": build, "python_lib": python_lib,
            "pythonpath": pythonpath}


@pytest.fixture
def ament_prefix(colcon, monkeypatch):
    """AMENT_PREFIX_PATH as `source install/setup.bash` sets it: only the scratch prefix."""
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(colcon["prefix"]))
    return colcon["prefix"]


def _sourced_env(colcon) -> dict[str, str]:
    """The environment of a shell that sourced the scratch workspace (and only it)."""
    return {**os.environ,
            "AMENT_PREFIX_PATH": str(colcon["prefix"]),
            "PYTHONPATH": os.pathsep.join(str(p) for p in colcon["pythonpath"])}


def _installed_distribution(pythonpath: list[Path]):
    """The one distribution record of this package on pythonpath (setuptools names it
    `input-design-ros` in egg-info, so compare normalised names)."""
    def canonical(name):
        return re.sub(r"[-_.]+", "-", name).lower()

    dists = [d for d in md.distributions(path=[str(p) for p in pythonpath])
             if canonical(d.metadata["Name"]) == canonical(PACKAGE)]
    assert len(dists) == 1, f"expected one {PACKAGE} distribution on {pythonpath}, got {len(dists)}"
    return dists[0]


def _ros2_run_executables(package: str) -> dict[str, Path]:
    """ros2run.api.get_executable_paths: executable files under <prefix>/lib/<package>."""
    base = Path(get_package_prefix(package)) / "lib" / package
    found = {}
    for dirpath, dirnames, filenames in os.walk(base):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        for filename in sorted(filenames):
            path = Path(dirpath) / filename
            if os.access(path, os.X_OK):
                found[filename] = path
    return found


def test_package_xml_is_a_format_3_ament_python_manifest():
    import xml.etree.ElementTree as ET

    import yaml

    root = ET.parse(SOURCE / "package.xml").getroot()  # fails on e.g. `--` inside a comment
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == PACKAGE
    assert root.findtext("export/build_type") == "ament_python"
    assert root.find("maintainer").get("email") and root.findtext("license")
    exec_depends = {e.text for e in root.findall("exec_depend")}
    for msg_pkg in ("rclpy", "std_msgs", "sensor_msgs", "nav_msgs", "trajectory_msgs",
                    "diagnostic_msgs", "rosgraph_msgs", "std_srvs"):
        assert msg_pkg in exec_depends, f"package.xml lacks <exec_depend>{msg_pkg}</exec_depend>"
    assert "python3-pytest" in {e.text for e in root.findall("test_depend")}
    # pip keys rosdistro lacks must be defined in rosdep.yaml (python3-cvxpy-pip is upstream)
    local = yaml.safe_load((SOURCE / "rosdep.yaml").read_text())
    for key in sorted(exec_depends):
        if key.endswith("-pip") and key != "python3-cvxpy-pip":
            assert key in local, f"{key} is neither in rosdistro nor in rosdep.yaml"
            assert local[key]["ubuntu"]["pip"]["packages"], key


def test_setup_py_declares_the_cli():
    assert EXECUTABLES.get("input-design") == "input_design_ros.cli.entry:main", EXECUTABLES
    assert "test" not in SETUP_PY["packages"] and PACKAGE in SETUP_PY["packages"]


@pytest.mark.slow
def test_package_found_through_ament_index(ament_prefix):
    marker = ament_prefix / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE
    assert marker.is_file(), f"ament index marker missing: {marker}"
    assert Path(get_package_prefix(PACKAGE)) == ament_prefix
    assert Path(get_package_share_directory(PACKAGE)) == ament_prefix / "share" / PACKAGE


@pytest.mark.slow
def test_share_holds_package_xml_config_and_launch(ament_prefix):
    share = ament_prefix / "share" / PACKAGE
    assert (share / "package.xml").read_bytes() == (SOURCE / "package.xml").read_bytes()
    shipped = [*sorted((SOURCE / "config").glob("*.yaml")), *sorted((SOURCE / "config").glob("*.json")),
               *sorted((SOURCE / "launch").glob("*.launch.py"))]
    assert any(f.name == "demo.launch.py" for f in shipped)
    for source in shipped:
        installed = share / source.parent.name / source.name
        assert installed.is_file(), f"{source.name} not installed to {installed}"
        assert installed.read_bytes() == source.read_bytes()


@pytest.mark.slow
def test_python_package_importable_from_the_workspace(colcon):
    env = _sourced_env(colcon)
    probe = subprocess.run(
        [sys.executable, "-c", "import input_design_ros; print(input_design_ros.__file__)"],
        env=env, cwd=colcon["prefix"], capture_output=True, text=True, timeout=60)
    assert probe.returncode == 0, probe.stderr
    module_file = probe.stdout.strip()
    # the workspace's copy (install) or the build-space symlink (symlink-install), never a
    # checkout that happens to be on sys.path
    roots = [colcon["python_lib"]] if colcon["mode"] == "install" else [colcon["build"]]
    assert any(Path(module_file).is_relative_to(r) for r in roots), module_file
    if colcon["mode"] == "install":
        assert not (colcon["python_lib"] / "test").exists(), "test/ must not be installed"


@pytest.mark.slow
def test_versions_agree(colcon):
    xml = (SOURCE / "package.xml").read_text()
    xml_version = re.search(r"<version>\s*([^<\s]+)\s*</version>", xml).group(1)
    dist = _installed_distribution(colcon["pythonpath"])
    assert dist.version == xml_version == input_design_ros.__version__, (
        "bump package.xml <version> (setup.py reads it) and input_design_ros.__version__ together")


@pytest.mark.slow
def test_every_console_script_is_a_ros2_run_executable(ament_prefix, colcon):
    assert EXECUTABLES, "setup.py declares no console_scripts"
    found = _ros2_run_executables(PACKAGE)
    missing = sorted(set(EXECUTABLES) - set(found))
    assert not missing, (f"declared in setup.py but not an executable file under "
                         f"{ament_prefix}/lib/{PACKAGE}/: {missing} (found: {sorted(found)}); "
                         f"setup.cfg must set install_scripts/script_dir to $base/lib/{PACKAGE}")
    bin_dir = ament_prefix / "bin"
    assert not bin_dir.exists() or not any(bin_dir.iterdir()), \
        f"scripts leaked into {bin_dir}, where `ros2 run` never looks"
    dist = _installed_distribution(colcon["pythonpath"])
    installed = {ep.name: ep.value for ep in dist.entry_points if ep.group == "console_scripts"}
    assert installed == EXECUTABLES


@pytest.mark.slow
@pytest.mark.ros  # runs every node executable (with --help)
@pytest.mark.parametrize("exe", sorted(EXECUTABLES))
def test_executable_runs_help(exe, ament_prefix, colcon):
    path = _ros2_run_executables(PACKAGE).get(exe)
    assert path is not None, f"{exe} is not a ros2-run executable of {PACKAGE}"
    # ros2run executes the file itself: its shebang picks the interpreter
    done = subprocess.run([str(path), "--help"], env=_sourced_env(colcon), cwd=colcon["prefix"],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, f"{path} --help exited {done.returncode}:\n{done.stderr}"
    assert "usage" in done.stdout.lower(), done.stdout
