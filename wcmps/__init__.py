"""wcmps: weakly-compressible Moving Particle Semi-implicit (WC-MPS) simulation of granular
flow out of silos, with a LIGGGHTS DEM reference and a validation layer.

The numerical method is described equation by equation in METHOD.md (shared with the project);
docstrings cite its equation numbers as "Eq. n".
"""

import os as _os

__version__ = "0.1.0"

# Numba's threading layer: OpenMP first. Measured here (2 cores, numba 0.68): with TBB the cost
# of a step grew steadily over a run (x10 after 1000 steps of a small tank, thread pool
# degradation), workqueue was 5 x slower than OpenMP, OpenMP stayed flat. A user's own
# NUMBA_THREADING_LAYER still wins.
if "NUMBA_THREADING_LAYER" not in _os.environ:
    import numba as _numba

    _numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]


def _numba_cache_dir() -> str:
    """A Numba cache folder keyed by a hash of this package's sources.

    Numba invalidates a cached kernel only when the kernel's own file changes, not when an
    inlined helper from another module does (``boundaries.wall_factors`` is inlined into the
    kernels of ``operators`` and ``viscous``): an edit or an upgrade could then silently run old
    machine code. Keying the folder on all sources makes every change compile afresh."""
    import hashlib
    from pathlib import Path

    digest = hashlib.sha256()
    for source in sorted(Path(__file__).parent.glob("*.py")):
        digest.update(source.name.encode())
        digest.update(source.read_bytes())
    base = _os.environ.get("XDG_CACHE_HOME") or _os.path.join(_os.path.expanduser("~"), ".cache")
    return _os.path.join(base, "wcmps", f"numba-{__version__}-{digest.hexdigest()[:16]}")


if "NUMBA_CACHE_DIR" not in _os.environ:  # a user's own cache folder still wins
    import numba as _numba_config_owner

    _numba_config_owner.config.CACHE_DIR = _numba_cache_dir()
