"""`python -m pamjax.hardware.qemu`: the rig firmware on QEMU (`pamjax.cli._qemu`)."""

import sys

from ..cli._qemu import main

if __name__ == "__main__":
    sys.exit(main())
