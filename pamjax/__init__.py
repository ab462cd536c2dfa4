"""pamjax: a differentiable JAX toolkit for PAM + spring antagonistic joints.

Importing pamjax turns on JAX's float64 mode (`jax_enable_x64`), because its results are compared
with finite differences and the paper's cost has flat steps that float32 blurs. Set the environment
variable `PAMJAX_X64=0` before importing to keep JAX's default. It also raises XLA:CPU's
small-loop threshold, so that the sequential optimisers' loops compile to single kernels
(`PAMJAX_XLA_TUNING=0` keeps XLA's default; see `pamjax._xla_flags`).
"""

import os as _os

import jax as _jax

if _os.environ.get("PAMJAX_X64", "1") != "0":
    _jax.config.update("jax_enable_x64", True)

from . import _xla_flags

# Before JAX creates its CPU backend, which reads XLA_FLAGS once (see pamjax._xla_flags).
_os.environ["XLA_FLAGS"] = _xla_flags.flags(_os.environ)

from . import _paper_values
from ._errors import InputError as InputError
from ._errors import RunFailed as RunFailed
from ._version import __version__ as __version__
from .analysis._calibrate import calibrate as calibrate
from .analysis._calibrate import calibration_record as calibration_record
from .analysis._distributions import Dist as Dist
from .analysis._grad_check import GradCheck as GradCheck
from .analysis._grad_check import grad_check as grad_check
from .analysis._implicit import ImplicitSensitivity as ImplicitSensitivity
from .analysis._implicit import implicit_sensitivity as implicit_sensitivity
from .analysis._robust import RobustResult as RobustResult
from .analysis._robust import robust_optimum as robust_optimum
from .analysis._sensitivity import SensitivityResult as SensitivityResult
from .analysis._sensitivity import sensitivity_table as sensitivity_table
from .analysis._sweep import SweepResult as SweepResult
from .analysis._sweep import sweep as sweep
from .identification._identify import Identified as Identified
from .identification._identify import identify as identify
from .model._config import load_toml as load_toml
from .model._config import paper_scenario as paper_scenario
from .model._config import preset as preset
from .model._config import save_toml as save_toml
from .model._controller import smc as smc
from .model._cost import INFEASIBLE_COST as INFEASIBLE_COST
from .model._cost import costs_at as costs_at
from .model._cost import total_cost as total_cost
from .model._gradients import cost_gradient as cost_gradient
from .model._gradients import field_gradients as field_gradients
from .model._metrics import step_metrics as step_metrics
from .model._plant import State as State
from .model._plant import euler_step as euler_step
from .model._rollout import UNSTABLE_COST as UNSTABLE_COST
from .model._rollout import Trajectory as Trajectory
from .model._rollout import cost_rollout as cost_rollout
from .model._rollout import rollout as rollout
from .model._scenario import Muscle as Muscle
from .model._scenario import Scenario as Scenario
from .model._simulate import Simulation as Simulation
from .model._simulate import simulate as simulate

#: Every number pamjax quotes from the paper, by table and figure (`pamjax._paper_values`).
paper_values = _paper_values


#: Names served by `pamjax.report`, imported on first use: the report stack loads matplotlib,
#: which `import pamjax` should not.
_REPORT_NAMES = ("reproduce", "readme_table", "load_report")


def __getattr__(name: str):
    if name in _REPORT_NAMES:
        from . import report

        return getattr(report, name)
    raise AttributeError(f"module 'pamjax' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_REPORT_NAMES])
