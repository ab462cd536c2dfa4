"""`python -m pamjax.validate` (also `pamjax validate`): the rig check, `cli/_validate_command`."""

import sys

from .cli._validate_command import build_parser, main  # noqa: F401 (this module's API)

if __name__ == "__main__":
    sys.exit(main())
