"""The `pamjax` command line (DESIGN.md section 4). Entry point: `main`."""

from ._main import main as main
