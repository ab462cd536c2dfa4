"""JAX's persistent compilation cache for the `pamjax` command line.

Every CLI call is a fresh process, which traces and compiles its programs again: about 1.5 s of a
3 s `pamjax optimize`. `enable()` (called first thing by the CLI, not by `import pamjax`) turns
JAX's persistent compilation cache on, so that a second call with the same programs loads them
from disk instead of compiling them. Where:

- `$PAMJAX_COMPILE_CACHE` if set: a directory, or `0` / `off` / `false` / `no` (or empty) to
  turn the cache off;
- otherwise `$XDG_CACHE_HOME/pamjax/jax`, `~/.cache/pamjax/jax` when XDG_CACHE_HOME is unset
  (the XDG base-directory rule);
- a cache directory the user gave JAX itself (`JAX_COMPILATION_CACHE_DIR`) is left as it is.

The cache keeps every program, however fast it compiled (JAX's default skips those under 1 s,
which is most of ours), and is bounded to `MAX_BYTES` by JAX's least-recently-used eviction, which
takes a file lock (`filelock`) around every read and write: two processes can share the directory.
A directory that cannot be created or written is reported in one line on stderr and the command
runs on without the cache (compiling as before); the exit code does not change.
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import TextIO

ENV = "PAMJAX_COMPILE_CACHE"
OFF = ("", "0", "off", "false", "no")
#: Upper bound of the cache directory's size; the least recently used entries go first.
MAX_BYTES = 1 << 30


def cache_dir(environ: Mapping[str, str] = os.environ) -> Path | None:
    """The directory the CLI caches compiled programs in, or None when turned off."""
    if ENV in environ:
        value = environ[ENV].strip()
        return None if value.lower() in OFF else Path(value).expanduser()
    xdg = environ.get("XDG_CACHE_HOME", "")
    # XDG: a relative XDG_CACHE_HOME is invalid and must be ignored.
    base = Path(xdg) if os.path.isabs(xdg) else Path.home() / ".cache"
    return base / "pamjax" / "jax"


def _check_writable(path: Path) -> None:
    path.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile(dir=path, prefix=".pamjax-probe-"):
        pass


def enable(environ: Mapping[str, str] = os.environ, stream: TextIO | None = None) -> Path | None:
    """Turn JAX's persistent compilation cache on in `cache_dir()`; returns the directory used.

    Returns None, changing nothing, when the cache is turned off, when JAX already has a cache
    directory, or when the directory is not writable (after one line on `stream`, stderr).
    """
    import jax

    if jax.config.jax_compilation_cache_dir:  # the user's own JAX setting
        return None
    path = None
    try:
        path = cache_dir(environ)
        if path is None:
            return None
        _check_writable(path)
    except (OSError, RuntimeError, ValueError) as exc:  # no home; a NUL byte in the path
        where = "the cache directory" if path is None else str(path)
        reason = getattr(exc, "strerror", None) or str(exc)
        print(
            f"pamjax: compile cache off ({where}: {reason}); set {ENV}=DIR to move it "
            f"or {ENV}=0 to turn it off",
            file=stream or sys.stderr,
        )
        return None
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_compilation_cache_max_size", MAX_BYTES)
    return path
