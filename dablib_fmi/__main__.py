"""``python -m dablib_fmi``: the command line (:func:`dablib_fmi.console.run`)."""

import sys

from .console import run

sys.exit(run())
