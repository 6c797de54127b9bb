"""isocert: ISO/TS 15066 certification and analysis for collaborative robot cells."""

import os

# The hot paths multiply tiny matrices (3 x 6, 100 ellipses), where a BLAS thread pool costs
# far more than it saves (measured: 50x slower on this 2-core machine). A user's explicit
# setting wins; this only takes effect when isocert is imported before numpy.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

__version__ = "0.1.0"
