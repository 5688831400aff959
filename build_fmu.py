"""Build the dablib-fmi FMUs: ``python build_fmu.py [--out DIR] [NAME ...]`` (default dist/)."""

import sys

from dablib_fmi.fmi.build import main

if __name__ == "__main__":
    sys.exit(main())
