"""Optimisers for the spring constant: dense grid (exact in 1-D), the paper's GDM + random walk, optax."""

from ._grid import GridResult as GridResult
from ._grid import grid_optimum as grid_optimum
from ._grid import grid_search as grid_search
from ._grid import k_grid as k_grid
