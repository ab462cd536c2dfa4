"""The scenarios a rig runs: the paper's equations as written, no model reading."""

from __future__ import annotations

from .._errors import InputError
from ..model._scenario import Scenario


def check_rig_reading(scenario: Scenario, what: str) -> Scenario:
    """`scenario`, refused (`InputError`) where it picks a model reading other than the paper's
    equations: `what` (the rig's firmware, the emulator, the QEMU board) runs those only."""
    changes = scenario.reading_changes()
    if changes:
        shown = ", ".join(f"{n}={v!r}" for n, v in changes.items())
        raise InputError(
            f"{what} runs the paper's equations as written; the model reading {shown} is for "
            "simulation only (docs/readings.md)"
        )
    return scenario
