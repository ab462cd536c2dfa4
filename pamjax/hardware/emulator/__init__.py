"""The rig emulator: a stand-in for the pamjax firmware, on a pseudo-terminal.

`python -m pamjax.hardware.emulator` (options: `pamjax.cli._emulator`) serves (`_server.py`: the
pty and its I/O loop) the firmware's state machine (`_firmware.py`, as
`hardware/firmware/src/pj_rig.c`) on a plant with a real rig's non-idealities (`_physics.py`,
pure JAX); `_fit.py` fits the `paper-rig` preset (`rig_presets.json`) to the paper's prototype
column (`python -m pamjax.hardware.fit_rig`).
"""
