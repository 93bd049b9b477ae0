"""Kinematic planners over (x, y, heading): curves (Dubins, Reeds-Shepp), footprint collision, the search, smoothing."""
