"""`python -m pamjax.hardware.bringup --port P`: bring-up checks (`pamjax.cli._bringup`)."""

import sys

from ..cli._bringup import main

if __name__ == "__main__":
    sys.exit(main())
