"""Keeping a 35 ms loop on time in a process that holds JAX: no full garbage collection mid-run.

A process that has imported and compiled JAX programs holds about a million tracked Python
objects. CPython's full (generation 2) collection walks all of them, and it runs whenever enough
new objects have survived since the last one, which a run's frames and rows make happen every few
seconds: a pause of 100-500 ms in the middle of a step response, longer than the rig's
host-mode watchdog and enough to delay samples past a tight one. `freeze_heap()`, called before
the rig is driven, moves every object alive into the permanent generation (`gc.freeze`), so later
collections only walk what the run itself allocates (milliseconds). It does not collect first:
that would be the same pause, and the little cyclic garbage pending then stays (a CLI's run).
"""

from __future__ import annotations

import gc


def freeze_heap() -> None:
    """Exempt every object alive now from later collections (see the module docstring)."""
    gc.freeze()
