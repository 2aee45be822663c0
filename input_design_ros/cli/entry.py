"""The ``input-design`` console script's entry point.

The CLI's imports (numpy, scipy, the design and bag code) take about a second; a Ctrl-C in
that second would otherwise end in a traceback from inside an import.  Here it is a one-line
message and exit status 130, as after the imports (``main.main``).
"""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    try:
        from .main import main as run
    except KeyboardInterrupt:
        print("input-design: interrupted", file=sys.stderr)
        return 130
    return run(argv)


if __name__ == "__main__":
    raise SystemExit(main())
