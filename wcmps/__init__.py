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
