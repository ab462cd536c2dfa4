"""pamjax: a differentiable JAX toolkit for PAM + spring antagonistic joints.

pamjax runs JAX in float64 (`jax_enable_x64`), because its results are compared with finite
differences and the paper's cost has flat steps that float32 blurs. Set the environment variable
`PAMJAX_X64=0` before importing to keep JAX's default. It also raises XLA:CPU's small-loop
threshold, so that the sequential optimisers' loops compile to single kernels
(`PAMJAX_XLA_TUNING=0` keeps XLA's default; see `pamjax._xla_flags`).

`import pamjax` itself is light: it does not import JAX, and the names below load their modules on
first use (`pamjax.total_cost`, `from pamjax import sweep`). That is what lets the command line
answer `--help` and bad input at once. JAX's settings above are applied the moment JAX is imported,
by pamjax or by anyone, in whichever order (`pamjax._jax_setup`).
"""

import os as _os

from . import _jax_setup, _xla_flags

# Before JAX creates its CPU backend, which reads XLA_FLAGS once (see pamjax._xla_flags).
_os.environ["XLA_FLAGS"] = _xla_flags.flags(_os.environ)
_jax_setup.install()

#: The public names, by the module (under pamjax) that defines them.
_PUBLIC = {
    "_errors": ("InputError", "RunFailed"),
    "analysis._calibrate": ("calibrate", "calibration_record"),
    "analysis._distributions": ("Dist",),
    "analysis._grad_check": ("GradCheck", "grad_check"),
    "analysis._implicit": ("ImplicitSensitivity", "implicit_sensitivity"),
    "analysis._robust": ("RobustResult", "robust_optimum"),
    "analysis._sensitivity": ("SensitivityResult", "sensitivity_table"),
    "analysis._sweep": ("SweepResult", "sweep"),
    "identification._identify": ("Identified", "identify"),
    "model._config": ("load_toml", "paper_scenario", "preset", "save_toml"),
    "model._controller": ("smc",),
    "model._cost": ("INFEASIBLE_COST", "costs_at", "total_cost"),
    "model._gradients": ("cost_gradient", "field_gradients"),
    "model._metrics": ("step_metrics",),
    "model._plant": ("State", "euler_step"),
    "model._rollout": ("UNSTABLE_COST", "Trajectory", "cost_rollout", "rollout"),
    "model._scenario": ("Muscle", "Scenario"),
    "model._simulate": ("Simulation", "simulate"),
    # the report stack (it loads matplotlib)
    "report": ("reproduce", "readme_table", "load_report"),
}
_WHERE = {name: module for module, names in _PUBLIC.items() for name in names}


def __getattr__(name: str):
    import importlib
    import importlib.util

    if name in _WHERE:
        value = getattr(importlib.import_module(f"{__name__}.{_WHERE[name]}"), name)
    elif name == "paper_values":
        #: Every number pamjax quotes from the paper, by table and figure.
        value = importlib.import_module(f"{__name__}._paper_values")
    elif name == "__version__":
        value = importlib.import_module(f"{__name__}._version").__version__
    elif not name.startswith("__") and importlib.util.find_spec(f"{__name__}.{name}"):
        value = importlib.import_module(f"{__name__}.{name}")  # a subpackage: pamjax.optimize
    else:
        raise AttributeError(f"module 'pamjax' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted([*globals(), *_WHERE, "paper_values", "__version__"])
