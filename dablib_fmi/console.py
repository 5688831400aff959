"""The ``dablib-fmi`` console script and ``python -m dablib_fmi``: a Ctrl-C at any moment,
also while the command line's own modules (argparse, pathlib, ...) are still being imported,
ends the process with one line and exit code 130, never a traceback.

This module imports nothing but :mod:`sys` before it installs that guard; the command line
itself is :func:`dablib_fmi.cli.main`, the line and the exit are :mod:`dablib_fmi.lifecycle`'s.
"""

from __future__ import annotations

import sys


def run() -> int:
    """Entry point of the console script: :func:`dablib_fmi.cli.main` on ``sys.argv``."""
    try:
        from .cli import main
    except KeyboardInterrupt:  # Ctrl-C while the command line's modules load
        from .lifecycle import INTERRUPTED, exit_interrupted

        print(INTERRUPTED, file=sys.stderr)
        exit_interrupted()
    return main()
