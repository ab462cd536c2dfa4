"""`python -m pamjax.validate --port PORT --spring-k K --out DIR`: replay the chosen spring on the
rig and compare with the simulation (also `pamjax validate`).

The command lives in `pamjax.cli._validate` (its options and messages in
`pamjax.cli._validate_command`, on `pamjax.cli._common` like every entry point); this module keeps
`python -m pamjax.validate`, `pamjax.validate.main(argv)` and `pamjax.validate.run`.
"""

import sys

from .cli._validate_command import build_parser, main

__all__ = ["build_parser", "main"]


def __getattr__(name: str):
    if name == "run":  # loads the rig code (and JAX)
        from .cli._validate import run

        return run
    raise AttributeError(f"module 'pamjax.validate' has no attribute {name!r}")


if __name__ == "__main__":
    sys.exit(main())
