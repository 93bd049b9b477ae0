"""Imported once by the sweep's forkserver before it forks any worker (``set_forkserver_preload``).

Importing it loads numpy, numba, pymunk, the env and the evaluation modules, and runs the default
planners once on a 4x4 map, so every forked worker starts with them loaded and their numba kernels
compiled (from the cache) instead of loading them again each. A worker still warms up its own specs.
"""

from envs.eval.backends import warm_up
from envs.eval.sweep import DEFAULT_PLANNERS

warm_up(DEFAULT_PLANNERS.split(","))
