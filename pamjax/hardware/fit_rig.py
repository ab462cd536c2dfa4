"""`python -m pamjax.hardware.fit_rig [--write]`: fit the emulator's `paper-rig` preset."""

import sys

from ..cli._fit_rig import main

if __name__ == "__main__":
    sys.exit(main())
