"""Build the dablib-fmi FMUs: ``python build_fmu.py [--fmi 2|3] [--out DIR] [NAME ...]``.

Default: FMI 2.0 into dist/; ``--fmi 3``: ACT, ExtAct, ProcAct, DGen (FMI 3.0) into dist/fmi3/.
"""

import sys

from dablib_fmi.fmi.build3 import main  # --fmi 2 (default): dablib_fmi.fmi.build.main

if __name__ == "__main__":
    sys.exit(main())
