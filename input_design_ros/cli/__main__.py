"""``python -m input_design_ros.cli``: the `input-design` command."""

import sys

from .entry import main

sys.exit(main())
