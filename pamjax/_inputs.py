"""Reading a file a user names: its kind and size are bounded before a byte of it is read.

Every input file (a scenario TOML, a validate log, its `validate.json`, a readings fit file, a
firmware image's header) is read through `read_input`, which refuses (`InputError`, one line):

- anything that is not a regular file: a directory, a device (`/dev/zero` would be read until the
  memory runs out), a FIFO or a socket (a FIFO with no writer blocks forever);
- a file larger than its budget (`BUDGETS`, bytes, each raised by its environment variable),
  saying the size and the limit; and a file that grows past it while it is read.

The budgets are a thousand times what pamjax itself writes for each kind, so no real input meets
them: a scenario TOML is about 1 kB, a validate log about 100 bytes per sample (validate's own
`--max-samples` default, 2e6 samples, is 200 MB).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from ._errors import InputError
from ._limits import _bytes, _env_number

#: kind -> (default budget in bytes, the environment variable that raises it).
BUDGETS: dict[str, tuple[float, str]] = {
    "config": (1e6, "PAMJAX_MAX_CONFIG_BYTES"),
    "log": (2.56e8, "PAMJAX_MAX_LOG_BYTES"),
    "record": (1e7, "PAMJAX_MAX_RECORD_BYTES"),
}


def budget(kind: str) -> int:
    """The byte budget of input `kind` in force (its environment variable, else the default)."""
    default, env = BUDGETS[kind]
    return int(_env_number(env, default))


def read_input(path: str | os.PathLike, what: str, kind: str, head: int | None = None) -> bytes:
    """The bytes of the regular file `path` (at most `head` of them when given), within the
    budget of `kind`; `InputError` naming `what` (e.g. "config file") otherwise."""
    limit = budget(kind)
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise InputError(f"{what} not found: {path}") from None
    except OSError as exc:
        raise InputError(f"cannot read {what} {path}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(info.st_mode):
        kind_name = _kind(info.st_mode)
        raise InputError(f"{what} {path} is {kind_name}, not a regular file: name a file")
    if head is None and info.st_size > limit:
        raise InputError(_too_big(what, path, f"is {_bytes(info.st_size)}", limit, kind))
    want = limit + 1 if head is None else head
    try:
        # O_NONBLOCK: if the path was swapped for a FIFO since the stat, open does not wait.
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
                raise InputError(f"{what} {path} is not a regular file: name a file")
            data = fh.read(want)
    except OSError as exc:
        raise InputError(f"cannot read {what} {path}: {exc.strerror or exc}") from None
    if head is None and len(data) > limit:
        raise InputError(_too_big(what, path, "grew while read", limit, kind))
    return data


def _too_big(what: str, path, how: str, limit: int, kind: str) -> str:
    env = BUDGETS[kind][1]
    return f"{what} {path} {how}: past the {_bytes(limit)} allowed ({env} raises it)"


def _kind(mode: int) -> str:
    for test, name in (
        (stat.S_ISDIR, "a directory"),
        (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ):
        if test(mode):
            return name
    return "not a plain file"


def text_of(data: bytes, what: str, path: str | os.PathLike | Path) -> str:
    """`data` as UTF-8 text (a byte-order mark dropped, as spreadsheets write one), or
    `InputError` naming the first byte that is not UTF-8."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(
            f"{what} {path} is not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset "
            f"{exc.start})"
        ) from None
