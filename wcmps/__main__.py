"""``python -m wcmps``: the same command line as the ``wcmps`` script (the shell, wcmps.cli)."""

import sys

from .cli import main

if __name__ == "__main__":  # importing this module (as tests walking the package do) runs nothing
    sys.exit(main())
