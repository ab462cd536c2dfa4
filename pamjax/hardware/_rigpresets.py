"""Emulator rig presets: `ideal` (the simulation itself) and `paper-rig` (fitted to Table V).

`paper-rig` is written by `python -m pamjax.hardware.fit_rig --write` (see `fit_rig.py`); its
`PAPER_RIG_META` says which scenario gains it was fitted with and how close it got.
"""

from ._rigmodel import RigParams

#: MPU6050-like sensor: noise and LSB of the angle and rate readings (used by `paper-rig`).
SENSOR = dict(noise_angle=0.002, noise_velocity=0.02, quant_angle=0.001, quant_velocity=0.0076)

# Fitted with the gains in PAPER_RIG_META; re-run the fit after recalibrating them.
PAPER_RIG = RigParams(
    dead_time=0.005099364024288779,
    lag=0.0010053693548166482,
    dead_zone=1.0096401378757383,
    friction=15.943174267238406,
    supply_deficit=9.975574935894786,
    **SENSOR,
)
PAPER_RIG_META: dict = {
    "fitted": True,
    **{
        "rms_rel_error": 0.06387873084704355,
        "rms_rel_error_simulation": 0.35121906934602964,
        "carrier": "dead_time",
        "scenario_gains": {
            "C1": 2.499513527681433,
            "C2": 15.86140114865473,
            "C3": 35.848177360230906,
        },
        "horizon_s": 5.0,
        "rig_total_errors": [
            18.03328839208792,
            17.917485712793788,
            17.773177327650966,
            17.468922930556303,
            47.53857233577675,
        ],
        "prototype": [19.321, 16.566, 17.818, 19.247, 48.89],
    },
}

RIG_PRESETS = {"ideal": RigParams(), "paper-rig": PAPER_RIG}
