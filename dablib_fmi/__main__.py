"""``python -m dablib_fmi``: the command line."""

import sys

from dablib_fmi.cli import main

sys.exit(main())
