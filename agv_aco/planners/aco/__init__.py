"""The ant colony planners: config (every option), heuristics (eq. 2, eq. 10), pheromone (eq. 6), kernels, the run."""
