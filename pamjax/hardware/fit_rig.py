"""`python -m pamjax.hardware.fit_rig [--write]`: fit the emulator's `paper-rig` preset.

The fit lives in `pamjax/hardware/emulator/_fit.py`; this entry point keeps its command.
"""

import sys

from .emulator._fit import main

if __name__ == "__main__":
    sys.exit(main())
