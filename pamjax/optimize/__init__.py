"""Optimisers for the spring constant: dense grid (exact in 1-D), the paper's GDM + random walk,
optax (adam, sgd) on log K, and the multi-variable design."""

from ._design import DesignResult as DesignResult
from ._design import design_optimize as design_optimize
from ._gdm import GdmConfig as GdmConfig
from ._gdm import GdmResult as GdmResult
from ._gdm import GdmRun as GdmRun
from ._gdm import gdm_minimize as gdm_minimize
from ._gdm import gdm_multistart as gdm_multistart
from ._gdm import gdm_optimum as gdm_optimum
from ._gdm import start_keys as start_keys
from ._gdm import walk_signs_at as walk_signs_at
from ._grid import GridResult as GridResult
from ._grid import grid_optimum as grid_optimum
from ._grid import grid_search as grid_search
from ._grid import k_grid as k_grid
from ._optax import OptaxResult as OptaxResult
from ._optax import optax_optimize as optax_optimize
from ._random_walk import table_steps as table_steps
