"""pamjax: a differentiable JAX toolkit for PAM + spring antagonistic joints.

Importing pamjax turns on JAX's float64 mode (`jax_enable_x64`), because its results are compared
with finite differences and the paper's cost has flat steps that float32 blurs. Set the environment
variable `PAMJAX_X64=0` before importing to keep JAX's default. It also raises XLA:CPU's
small-loop threshold, so that the sequential optimisers' loops compile to single kernels
(`PAMJAX_XLA_TUNING=0` keeps XLA's default; see `pamjax._xla_flags`).
"""

import os as _os
from importlib.metadata import PackageNotFoundError as _PackageNotFoundError
from importlib.metadata import version as _version

import jax as _jax

if _os.environ.get("PAMJAX_X64", "1") != "0":
    _jax.config.update("jax_enable_x64", True)

from . import _xla_flags

# Before JAX creates its CPU backend, which reads XLA_FLAGS once (see pamjax._xla_flags).
_os.environ["XLA_FLAGS"] = _xla_flags.flags(_os.environ)

from ._calibrate import calibrate as calibrate
from ._calibrate import calibration_record as calibration_record
from ._controller import smc as smc
from ._cost import INFEASIBLE_COST as INFEASIBLE_COST
from ._cost import total_cost as total_cost
from ._distributions import Dist as Dist
from ._errors import InputError as InputError
from ._errors import RunFailed as RunFailed
from ._gradients import cost_gradient as cost_gradient
from ._gradients import field_gradients as field_gradients
from ._gradients import grad_check as grad_check
from ._identify import Identified as Identified
from ._identify import identify as identify
from ._implicit import implicit_sensitivity as implicit_sensitivity
from ._metrics import step_metrics as step_metrics
from ._plant import State as State
from ._plant import euler_step as euler_step
from ._report import readme_table as readme_table
from ._report import reproduce as reproduce
from ._robust import RobustResult as RobustResult
from ._robust import robust_optimum as robust_optimum
from ._rollout import Trajectory as Trajectory
from ._rollout import cost_rollout as cost_rollout
from ._rollout import rollout as rollout
from ._scenario import Muscle as Muscle
from ._scenario import Scenario as Scenario
from ._scenario import load_toml as load_toml
from ._scenario import paper_scenario as paper_scenario
from ._scenario import preset as preset
from ._scenario import save_toml as save_toml
from ._sensitivity import SensitivityResult as SensitivityResult
from ._sensitivity import sensitivity_table as sensitivity_table
from ._simulate import Simulation as Simulation
from ._simulate import simulate as simulate
from ._sweep import SweepResult as SweepResult
from ._sweep import sweep as sweep

try:
    __version__ = _version("pamjax")
except _PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0"
