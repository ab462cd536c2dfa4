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
IDENTIFIABLE = ("F0", "F1", "K0", "K1", "B0", "B1")
