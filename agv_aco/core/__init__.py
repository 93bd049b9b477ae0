"""The grid world of the paper: the map, the move rules, connectivity, geometry and path metrics."""
