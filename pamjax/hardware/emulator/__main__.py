"""`python -m pamjax.hardware.emulator`: the rig emulator on a pty (`pamjax.cli._emulator`)."""

import sys

from ...cli._emulator import main

if __name__ == "__main__":
    sys.exit(main())
