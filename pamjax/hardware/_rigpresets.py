"""Emulator rig presets: `ideal` (the simulation itself) and `paper-rig` (fitted to Table V).

`paper-rig` is written by `python -m pamjax.hardware.fit_rig --write` (see `fit_rig.py`); its
`PAPER_RIG_META` says which scenario gains it was fitted with and how close it got.
"""

from ._rigmodel import RigParams

#: MPU6050-like sensor: noise and LSB of the angle and rate readings (used by `paper-rig`).
SENSOR = dict(noise_angle=0.002, noise_velocity=0.02, quant_angle=0.001, quant_velocity=0.0076)

PAPER_RIG = RigParams(dead_time=0.0, lag=0.0, dead_zone=0.0, friction=0.0, **SENSOR)
PAPER_RIG_META: dict = {"fitted": False}

RIG_PRESETS = {"ideal": RigParams(), "paper-rig": PAPER_RIG}
