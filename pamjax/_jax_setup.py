"""What pamjax sets in JAX, applied the moment JAX is imported.

`import pamjax` does not import JAX (its public names load on first use, see `pamjax/__init__`),
so that the command line answers `--help`, `params` and bad input before JAX's seconds of import.
What pamjax needs from JAX is applied when JAX is imported, whoever imports it, or at once if it
is imported already (`install`, called by `import pamjax`):

- float64 (`jax_enable_x64`) unless `PAMJAX_X64=0` (see `pamjax/__init__`);
- whatever was asked with `on_import`: the `Scenario` and `Muscle` pytrees
  (`model._scenario.register_pytrees`, asked when that module is imported), the command line's
  compile cache.

The hook is a finder at the front of `sys.meta_path` that answers only for the name "jax": it asks
the other finders for JAX's own spec and runs the setup right after JAX's `__init__` has run; the
module keeps JAX's own loader. It removes itself once JAX is imported.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable
from types import ModuleType

_pending: list[Callable[[ModuleType], None]] = []
_configured = False


def on_import(callback: Callable[[ModuleType], None]) -> None:
    """Call `callback(jax)` once JAX is imported and pamjax's setup applied (now, if it is)."""
    if _configured:
        callback(sys.modules["jax"])
    else:
        _pending.append(callback)


def install() -> None:
    """Set JAX up now if it is imported, else when it is (idempotent)."""
    if "jax" in sys.modules:
        _configure(sys.modules["jax"])
    elif not any(isinstance(f, _JaxFinder) for f in sys.meta_path):
        sys.meta_path.insert(0, _JaxFinder())


def _configure(jax: ModuleType) -> None:
    global _configured
    if _configured:
        return
    _configured = True
    if os.environ.get("PAMJAX_X64", "1") != "0":
        jax.config.update("jax_enable_x64", True)
    while _pending:
        _pending.pop(0)(jax)


class _JaxFinder:  # a meta path finder (importlib.abc.MetaPathFinder, without its import)
    def find_spec(self, fullname, path, target=None):
        if fullname != "jax":
            return None
        for finder in sys.meta_path:
            find = getattr(finder, "find_spec", None)
            if finder is self or find is None:
                continue
            spec = find(fullname, path, target)
            if spec is not None and spec.loader is not None:
                spec.loader = _ThenConfigure(spec.loader)
                return spec
        return None


class _ThenConfigure:  # a loader
    """JAX's loader, followed by `_configure`; the module is left with JAX's own loader."""

    def __init__(self, loader):
        self.loader = loader

    def create_module(self, spec):
        return self.loader.create_module(spec)

    def exec_module(self, module):
        module.__loader__ = module.__spec__.loader = self.loader
        self.loader.exec_module(module)
        sys.meta_path[:] = [f for f in sys.meta_path if not isinstance(f, _JaxFinder)]
        _configure(module)
