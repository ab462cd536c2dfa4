"""The `pamjax` command line (docs/architecture.md). Entry point: `main`."""

from ._main import main as main
