"""``python3 -m dem_reference ...``: the same entry point as ``wcmps dem``."""

import sys

from .pipeline import main

sys.exit(main())
