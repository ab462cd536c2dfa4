"""Keeping a 35 ms loop on time in a process that holds JAX: no full garbage collection mid-run.

A process that has imported and compiled JAX programs holds about a million tracked Python
objects. CPython's full (generation 2) collection walks all of them, and it runs whenever enough
new objects have survived since the last one, which a run's frames and rows make happen every few
seconds: a pause of 100-500 ms in the middle of a step response, longer than the rig's
host-mode watchdog and enough to delay samples past a tight one. `freeze_heap()` collects once,
before the rig is driven, and moves every surviving object into the permanent generation
(`gc.freeze`), so later collections only walk what the run itself allocates (milliseconds).
"""

from __future__ import annotations

import gc


def freeze_heap() -> None:
    """Collect now and exempt every object alive from later collections (see the module doc)."""
    gc.collect()
    gc.freeze()
