"""`input-design` run as a user runs it: ``python -m input_design_ros.cli`` in a subprocess."""

import subprocess
import sys


def cli(*args, check=True):
    proc = subprocess.run([sys.executable, "-m", "input_design_ros.cli", *map(str, args)],
                          capture_output=True, text=True, timeout=300)
    if check and proc.returncode != 0:
        raise AssertionError(f"exit {proc.returncode}: {proc.stderr}")
    return proc
