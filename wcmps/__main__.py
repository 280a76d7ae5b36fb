"""``python -m wcmps``: the same command line as the ``wcmps`` script."""

import sys

from .cli import main

sys.exit(main())
