"""``python -m dablib_fmi``: the command line."""

import sys

from .cli import main

sys.exit(main())
