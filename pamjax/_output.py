"""What pamjax writes for people and for programs: the progress bar and strict JSON.

pamjax's results are frozen dataclasses with a `to_dict()` (plain data, the `--json` object);
`fields_of` is where such a `to_dict` starts.

People read a one-line progress bar on stderr, drawn only when stderr is a terminal, so logs and
`--json` output stay clean. Programs read JSON that is strict (`allow_nan=False`): a float that is
not finite ("never settles", a diverged rollout) becomes null, and numpy or JAX scalars and arrays
become plain numbers and lists. The CLI's `--json`, report.json and validate.json all go through
`to_json`.

A run that writes files writes them into a `RunDir`: one run per directory, never two runs' files
side by side (`pamjax reproduce --out`, `python -m pamjax.validate --out`).
"""

from __future__ import annotations

import dataclasses
import fcntl
import json
import math
import os
import secrets
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from ._errors import InputError


class Progress:
    """`bar = Progress(total, "label"); bar.update(n); bar.close()`: one line on stderr.

    Silent when `enabled` is false, `total` is 0 or the stream is not a terminal. Drawn when made,
    then at most five times a second (and at the end), with the count, the elapsed time and the
    rate.
    """

    def __init__(self, total: int, label: str, enabled: bool = True, stream=None):
        self.stream = sys.stderr if stream is None else stream
        is_tty = getattr(self.stream, "isatty", lambda: False)()
        self.enabled = bool(enabled) and total > 0 and is_tty
        self.total, self.label, self.done = total, label, 0
        self.start = time.perf_counter()
        self._last = -1.0
        self.update(0)  # drawn at once: the first step may be a compile of seconds

    def update(self, n: int = 1) -> None:
        self.done = min(self.total, self.done + n)
        now = time.perf_counter()
        if not self.enabled or (now - self._last < 0.2 and self.done < self.total):
            return
        self._last = now
        elapsed = now - self.start
        rate = self.done / elapsed if elapsed > 0 else 0.0
        bar = "#" * int(30 * self.done / self.total)
        self.stream.write(
            f"\r{self.label} [{bar:<30}] {self.done}/{self.total} {elapsed:6.1f}s {rate:,.0f}/s"
        )
        self.stream.flush()

    def close(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


def fields_of(result: Any, *names: str) -> dict[str, Any]:
    """`{name: result.name}` for `names` (default: every field of the dataclass `result`), in that
    order: where a result's `to_dict` starts."""
    names = names or tuple(f.name for f in dataclasses.fields(result))
    return {name: getattr(result, name) for name in names}


def jsonable(value: Any) -> Any:
    """`value` as plain JSON data: dicts (keys as strings), lists, numbers, strings, None.

    Non-finite floats become None; numpy and JAX scalars and arrays become numbers and lists.
    """
    if isinstance(value, float):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if hasattr(value, "tolist") and callable(value.tolist):  # numpy / JAX arrays and scalars
        return jsonable(value.tolist())
    return value


def to_json(value: Any, **kwargs) -> str:
    """Strict JSON text of `value` (see `jsonable`); `kwargs` go to `json.dumps` (e.g. indent)."""
    return json.dumps(jsonable(value), allow_nan=False, **kwargs)


class RunDir:
    """A run's output directory (`--out`): created if missing; one run's files at a time.

    `files` are the names a run writes there. `check()`, before any work, takes the directory's
    lock (an exclusive `flock` on the directory itself, so no lock file is left behind; held until
    `release()` or the process ends: a second run into the same directory while this one writes
    is refused, `--overwrite` or not) and refuses
    (`InputError`) an empty path, a directory that cannot be written, a non-file under one of
    those names, and a directory that already holds some of them (an earlier run) unless
    `overwrite`; `clear()` (with `overwrite`, once the new run has started) deletes them, so a
    directory never holds two runs' files side by side. Other files are left alone. `write`
    puts a whole file or nothing (a kill mid-write leaves no truncated file).
    """

    def __init__(self, path: str, files: tuple[str, ...], overwrite: bool, option: str = "--out"):
        self.raw, self.path = path, Path(path)
        self.files, self.overwrite, self.option = tuple(files), overwrite, option
        self._lock = None

    def check(self) -> RunDir:
        out, opt = self.path, self.option
        if not str(self.raw).strip():
            raise InputError(f"{opt} is empty: give the directory for this run's files")
        try:
            out.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryFile(dir=out):
                pass
        except OSError as exc:
            raise InputError(f"cannot write to {opt} {out}: {exc.strerror or exc}") from None
        self._take_lock()
        used = []
        for name in self.files:
            path = out / name
            if path.is_symlink() or path.is_file():
                used.append(name)
            elif os.path.lexists(path):
                raise InputError(
                    f"{opt} {out}: {name} there is a directory or other non-file, not a run's "
                    f"file; remove it or choose another {opt}"
                )
        if used and not self.overwrite:
            shown = ", ".join(used[:4]) + (f" and {len(used) - 4} more" if len(used) > 4 else "")
            raise InputError(
                f"{opt} {out} already holds a run ({shown}): choose another directory, "
                "or pass --overwrite to delete that run first"
            )
        return self

    def _take_lock(self) -> None:
        if self._lock is not None:
            return
        fd = os.open(self.path, os.O_RDONLY | os.O_DIRECTORY)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise InputError(
                f"{self.option} {self.path}: another pamjax run is writing there right now"
                " (choose another directory, or wait for it)"
            ) from None
        self._lock = fd

    def __del__(self) -> None:
        self.release()

    def release(self) -> None:
        """Let another run use the directory (dropping the RunDir or the process's exit does it
        too)."""
        if self._lock is not None:
            os.close(self._lock)  # closing the descriptor drops the lock
            self._lock = None

    def clear(self) -> None:
        """With `overwrite`: delete the earlier run's files (only those named in `files`)."""
        if self.overwrite:
            for name in self.files:
                path = self.path / name
                if path.is_symlink() or path.is_file():
                    path.unlink()

    def write(self, name: str, text: str) -> None:
        """Write a whole file or nothing."""
        write_whole(self.path / name, lambda tmp: tmp.write_text(text))


def write_whole(path: str | os.PathLike, write) -> Path:
    """`write(tmp)` to a temporary file beside `path`, then renamed onto `path`: the file is
    there whole or not at all (a full disk or a kill mid-write leaves the old file, or none,
    and no partial one). The temporary file keeps `path`'s extension, for writers that pick
    the format by it (matplotlib). Returns `path`."""
    path = Path(path)
    # Created by `write` itself, so with the permissions any new file gets (the umask's).
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.{secrets.token_hex(4)}{path.suffix}")
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path
