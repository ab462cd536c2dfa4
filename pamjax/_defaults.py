"""Settings of pamjax's analyses that the command line shows (defaults, choices) before it loads
JAX: they live here, in a module without JAX, and the analyses take them from here."""

from __future__ import annotations

#: Candidate horizons (s) of the calibration to Table V (`analysis._calibrate`).
CALIBRATION_HORIZONS = (2.0, 3.0, 4.0, 5.0, 6.0)
#: Relative FDM step of eq 22: dK = FDM_REL_STEP * max(|K|, 1) (`model._gradients`).
FDM_REL_STEP = 1e-6
#: How the sensitivity study re-finds K* (`analysis._sensitivity`).
SENSITIVITY_METHODS = ("grid", "gdm")
#: The muscle coefficients identification can fit (`identification._fit`).
MUSCLE = ("F0", "F1", "K0", "K1", "B0", "B1")
#: The rig's effects identification can fit (`model._effects`).
EFFECTS = ("friction", "dead_zone", "dead_time", "valve_tau", "supply_deficit", "viscous")
IDENTIFIABLE = MUSCLE + EFFECTS
#: What `identify` fits by default: the muscle and the rig's effects, less `viscous` (in an
#: open-loop replay a viscous joint friction is B0 2 / m exactly: the two cannot be told apart).
DEFAULT = tuple(n for n in IDENTIFIABLE if n != "viscous")
