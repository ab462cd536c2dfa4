"""Compiled executables kept whole between command-line calls.

JAX's persistent cache (`_compile_cache`) saves the compile, but every process still traces and
lowers its programs to find the cache key: about half a second of a repeated `pamjax cost`.
`call(fn, *args)` is `jax.jit(fn)(*args)` that skips that too: the compiled executable is
serialized (`jax.experimental.serialize_executable`) into the CLI's cache directory under a key
of everything that determines it, and a later process with the same key loads it and calls it
without tracing.

The key is a SHA-256 of: the source of every pamjax module (any edit changes it), the JAX and
jaxlib versions, the backend, its devices, float64 on or off, `XLA_FLAGS`, the function's name,
and the arguments' structure (the pytree, with its static fields) and each leaf's shape, dtype
and weak type. An entry is sealed like the compile cache's (`_compile_cache.seal`: its key and
a digest of its bytes); one that does not unseal, load or run is deleted and the program
compiled as if there were none. The program stored is compiled by XLA, past JAX's persistent
cache (whose executables serialize without their object code). At most `MAX_ENTRIES` are kept
(the oldest go first). Without the CLI's cache (`_compile_cache.enable` not called, or the cache
off) `call` is plain `jax.jit`.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import pickle
import tempfile
from pathlib import Path

import jax
import jaxlib

from . import _compile_cache

SUBDIR = "executables"
MAX_ENTRIES = 64
_PACKAGE = Path(__file__).resolve().parent


@functools.cache
def source_digest() -> str:
    """SHA-256 of every pamjax module's path and bytes (the code a program was traced from)."""
    h = hashlib.sha256()
    for path in sorted(_PACKAGE.rglob("*.py")):
        h.update(str(path.relative_to(_PACKAGE)).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def key(fn, args) -> str:
    """The key of `jax.jit(fn)` compiled for `args` in this process (module docstring)."""
    leaves, tree = jax.tree.flatten((args, {}))
    devices = jax.devices()
    parts = [
        source_digest(),
        jax.__version__,
        jaxlib.__version__,
        jax.default_backend(),
        f"{len(devices)} x {devices[0].device_kind}",
        str(jax.config.jax_enable_x64),
        os.environ.get("XLA_FLAGS", ""),
        f"{fn.__module__}.{fn.__qualname__}",
        str(tree),
        *(f"{jax.typeof(x).str_short()} weak={jax.typeof(x).weak_type}" for x in leaves),
    ]
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


def call(fn, *args):
    """`jax.jit(fn)(*args)`, its executable loaded from or stored in the CLI's cache."""
    directory = _compile_cache.directory
    if directory is None:
        return jax.jit(fn)(*args)
    name = key(fn, args)
    path = Path(directory) / SUBDIR / name
    compiled = _load(path, name, args)
    if compiled is not None:
        try:
            return compiled(*args)
        except jax.errors.JaxRuntimeError:  # it loaded but does not run: compile instead
            _drop(path)
    compiled = _compile(fn, args)
    _store(path, name, compiled)
    return compiled(*args)


def _compile(fn, args):
    """`fn` compiled for `args` by XLA itself. Not from JAX's persistent cache: an executable
    loaded from there serializes without its object code (it loads, then fails to run). JAX
    decides once per process whether it reads that cache, so turning the cache off alone does
    not stop a process that has used it from reading it: its memo is reset (`reset_cache`) on
    the way in and out. Nor from JAX's memory: `jax.jit` keeps the executable of every program it
    compiled (or loaded from that cache) by the traced program, so `fn` is traced afresh, through
    a wrapper of its own."""
    from jax._src import compilation_cache

    reset = getattr(compilation_cache, "reset_cache", lambda: None)
    enabled = jax.config.jax_enable_compilation_cache
    jax.config.update("jax_enable_compilation_cache", False)
    reset()
    try:
        return jax.jit(functools.wraps(fn)(lambda *a: fn(*a))).lower(*args).compile()
    finally:
        jax.config.update("jax_enable_compilation_cache", enabled)
        reset()


def _drop(path: Path) -> None:
    with contextlib.suppress(OSError):
        path.unlink()


def _load(path: Path, name: str, args):
    from jax.experimental.serialize_executable import deserialize_and_load

    try:
        entry = path.read_bytes()
    except OSError:
        return None
    value = _compile_cache.unseal(name, entry)
    try:
        if value is None:
            raise ValueError("not sealed for its key")
        payload, out_tree = pickle.loads(value)
        return deserialize_and_load(payload, jax.tree.structure((args, {})), out_tree)
    except Exception:  # whatever a broken entry raises: compile instead
        _drop(path)
        return None


def _store(path: Path, name: str, compiled) -> None:
    """Write the entry whole (a temporary file renamed), then drop the oldest beyond
    `MAX_ENTRIES`; a directory that cannot be written leaves the call uncached."""
    from jax.experimental.serialize_executable import serialize

    try:
        payload, _, out_tree = serialize(compiled)
        entry = _compile_cache.seal(name, pickle.dumps((payload, out_tree)))
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path.parent, prefix=".tmp-", delete=False) as fh:
            fh.write(entry)
        os.replace(fh.name, path)
        entries = sorted(
            (p for p in path.parent.iterdir() if not p.name.startswith(".")),
            key=lambda p: p.stat().st_mtime,
        )
        for old in entries[:-MAX_ENTRIES]:
            with contextlib.suppress(FileNotFoundError):  # another process took it first
                old.unlink()
    except Exception:  # an unserializable program, a full disk: the call stays uncached
        pass
