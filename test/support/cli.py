"""`input-design` run as a user runs it: the installed console script in a subprocess.

The script is the one of this interpreter's environment (``.venv/bin/input-design``); where it is
missing (the package imported from a source tree) ``python -m input_design_ros.cli``, which
test/cli/test_main.py also checks on its own.
"""

import subprocess
import sys
from pathlib import Path

_SCRIPT = Path(sys.executable).parent / "input-design"
COMMAND = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "input_design_ros.cli"]


def cli(*args, check=True, timeout=300):
    proc = subprocess.run([*COMMAND, *map(str, args)], capture_output=True, text=True, timeout=timeout)
    if check and proc.returncode != 0:
        raise AssertionError(f"exit {proc.returncode}: {proc.stderr}")
    return proc
