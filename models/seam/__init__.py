"""Seam segmentation: Mask R-CNN detector + full-resolution refiner (build, data, train, ...).

OpenMP's default busy-wait makes a 2-thread torch process up to 20x slower when the 2 cores are
shared with other jobs (measured: a refiner forward 2,159 ms busy-waiting, 42 ms passive, 108 ms
on one thread, load average 13). PASSIVE must be set before torch starts its thread pool, so it
is set here, on first import of this package, unless the caller chose otherwise.
"""

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")
