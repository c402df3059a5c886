"""The fast CPU path: the spec as a numba kernel, bit-exact with :mod:`cornerpipe.model`.

:mod:`cornerpipe.cpu.kernel` is the compiled kernel (how it works is said there),
:mod:`cornerpipe.cpu.driver` the Python around it: threads, bands, and the functions below.

numba compiles the kernel once and keeps it on disk (``cache=True``); :func:`warm_up` loads
or compiles it and says how long that took.

The tunables (THREADS, PARALLEL_MIN_PIXELS, BANDS_PER_THREAD, MIN_BAND_ROWS, OUTPUT_SHARE) live
in :mod:`cornerpipe.cpu.driver`, which reads them at every call: set them there. They are not
re-exported here, where setting one would change nothing.
"""

from . import cache  # noqa: F401  (first: keys numba's cache before the kernels are defined)
from .driver import cache_state, compiled_before, cpu_corners, cpu_maps, warm_up
from .features import cpu_describe, cpu_features, warm_up_features
from .grid import cpu_select
from .harris import cpu_harris
from .kernel import BLOCK

__all__ = ["cpu_corners", "cpu_maps", "cpu_harris", "cpu_select", "cpu_features", "cpu_describe",
           "warm_up", "warm_up_features", "compiled_before", "cache_state", "BLOCK"]
