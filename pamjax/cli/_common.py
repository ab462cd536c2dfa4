"""The plumbing every command-line entry point shares: parser, scenario options, types, exit codes.

- `Parser`: argparse that raises `InputError` (exit 2, one line on stderr) instead of printing its
  usage and exiting;
- `add_scenario_options` / `scenario_from_args`: the `--preset`, `--config FILE.toml` and repeatable
  `--set NAME=VALUE` group, and the scenario it names (preset, then the file, then each --set);
- `add_json_option` and `to_json` (strict JSON, from `pamjax._output`); `check_finite`, the last
  guard that no NaN or inf reaches a result;
- argument types that name the bad value and the limit: numbers (`finite_float`,
  `positive_float`, `non_negative_float`: ASCII, finite), counts (`positive_int`,
  `non_negative_int`: an integer in any notation, "1e6" included, up to 2^63 - 1), `seed`
  ([0, 2^32 - 1]), `int_in(low, high)`, and `output_file` (a file that can be written,
  checked before any work; a directory gets a default name); the options several commands share
  (`add_seed_option`, `add_values_option`);
- `exit_code(prog, run)`: the exit-code rule, 0 done, 1 a run that failed or was interrupted
  (`RunFailed`, Ctrl-C, SIGTERM, SIGHUP; or stdout closed by its reader, silently), 2 bad input
  (`InputError`), each with one line on stderr, never a traceback; `emit` prints text that may
  hold undecodable file-name bytes.

`pamjax SUBCOMMAND` (`pamjax.cli._main`) is built from these; so are the other entry points.
The limits themselves (seed and count ranges, the work budget) are `pamjax._limits`', shared with
the Python API.
"""

from __future__ import annotations

import argparse
import math
import os
import shlex
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .. import _limits as limits
from .._errors import InputError, RunFailed
from .._output import to_json as to_json
from .._signals import interrupts as interrupts
from ..model._config import PRESETS, load_toml, parse_assignment, parse_number, preset
from ..model._ranges import INFEASIBLE_COST, check_ranges, warning_line
from ..model._scenario import Scenario


class HelpFormatter(argparse.HelpFormatter):
    """Every option's help ends with its default, unless the help names it already or there is
    none to show (None, False: a flag)."""

    def _get_help_string(self, action):
        text = action.help or ""
        shown = action.default not in (None, False, [], argparse.SUPPRESS)
        if shown and "default" not in text and (action.option_strings or action.nargs == "?"):
            text += " (default %(default)s)"
        return text


class Parser(argparse.ArgumentParser):
    """argparse that raises `InputError` with argparse's message (exit 2, one line, signed once by
    the entry point: `pamjax: error: argument --k: ...`) instead of printing usage and exiting,
    and shows every option's default (`HelpFormatter`)."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        raise InputError(message)


def add_scenario_options(parser) -> None:
    """`--preset NAME`, `--config FILE.toml` and repeatable `--set NAME=VALUE` on `parser` (a
    parser or an argument group); read them back with `scenario_from_args`."""
    parser.add_argument(
        "--preset", default="paper", help=f"built-in scenario ({', '.join(PRESETS)})"
    )
    parser.add_argument("--config", metavar="FILE.toml", help="scenario TOML applied on the preset")
    parser.add_argument(
        "--set",
        dest="assignments",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override one field by its symbol (repeatable), e.g. --set C2=50",
    )


#: What each mode of a study that perturbs the muscle does with the controller (`with_mode`).
MODE_MEANING = {
    "matched": "the controller is redesigned for every perturbed or sampled muscle",
    "mismatch": "the controller keeps the nominal muscle's model, only the plant moves",
}


def add_mode_option(parser, default: str, question: str) -> None:
    """`--mode matched|mismatch` (`--tolerance-mode`, its older spelling, still read), for every
    study that perturbs the muscle. The default follows the study's question (`question`, said in
    the help): one about the design (which K* for the muscle it is built for) is matched, one
    about tolerances (how a joint designed on the nominal muscle does) is mismatch."""
    from ..model._scenario import MODES

    meaning = "; ".join(f"{m}: {MODE_MEANING[m]}" for m in MODES)
    parser.add_argument(
        "--mode",
        choices=MODES,
        default=default,
        help=f"{meaning} (default {default}: {question})",
    )
    parser.add_argument("--tolerance-mode", dest="mode", choices=MODES, help=argparse.SUPPRESS)


def add_json_option(parser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object to stdout")


def add_seed_option(parser, what: str) -> None:
    """`--seed S` (an integer in [0, 2^32 - 1], default 0): the PRNG seed of `what`."""
    parser.add_argument("--seed", type=seed, default=0, metavar="S", help=f"PRNG seed of {what}")


def add_values_option(parser, flag: str, kind, default, metavar: str, help: str) -> None:
    """`FLAG V [V ...]`: one or more values, each read by `kind` (an argument type, or `str`);
    `default` is a sequence."""
    parser.add_argument(
        flag, nargs="+", type=kind, default=list(default), metavar=metavar, help=help
    )


def scenario_from_args(
    args: argparse.Namespace, overrides: dict | None = None, spring_k: float | None = None
) -> Scenario:
    """The preset, then --config, then each --set, then `overrides` (field -> value), validated.

    Effective muscle values outside their nominal range (an identified F0 < 0, ...) are said in
    one stderr line; with `spring_k`, the spring the joint will run with, K0 + K <= 0 is refused.
    """
    scenario = preset(args.preset)
    if args.config:
        scenario = load_toml(args.config, base=scenario)
    changes = dict(parse_assignment(text) for text in args.assignments)
    changes.update(overrides or {})
    scenario = scenario.replace(**changes) if changes else scenario
    line = warning_line(check_ranges(scenario, k=spring_k))
    if line:
        emit(f"pamjax: {line}", sys.stderr)
    return scenario


def emit(text: str, stream=None) -> None:
    """Print `text` and a newline on `stream` (default stdout), writing characters the stream
    cannot encode (a file name's undecodable bytes, which Python keeps as lone surrogates) as
    backslash escapes instead of raising UnicodeEncodeError."""
    stream = sys.stdout if stream is None else stream
    encoding = getattr(stream, "encoding", None) or "utf-8"
    stream.write(text.encode(encoding, "backslashreplace").decode(encoding, "replace") + "\n")
    stream.flush()


def exit_code(prog: str, run: Callable[[], int]) -> int:
    """`run()`'s exit code, or 2 for `InputError` and 1 for `RunFailed` or an interrupt, with one
    line on stderr (`PROG: error: ...`, `PROG: run failed: ...`, `PROG: interrupted (...)`)."""
    try:
        return run()
    except InputError as exc:
        emit(f"{prog}: error: {_one_line(exc)}", sys.stderr)
        return 2
    except RunFailed as exc:
        emit(f"{prog}: run failed: {_one_line(exc)}", sys.stderr)
        return 1
    except KeyboardInterrupt as exc:
        emit(f"{prog}: interrupted" + (f" ({exc})" if str(exc) else ""), sys.stderr)
        return 1
    except BrokenPipeError:  # whoever read stdout went away (`pamjax ... | head -1`)
        # Point stdout at /dev/null so the interpreter's last flush does not fail a second time.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


#: The longest error line printed: a value echoed in a message (a 10 MB TOML string) is cut.
MAX_LINE = 1000


def _one_line(exc: BaseException) -> str:
    """The message on one line, at most `MAX_LINE` characters (the cut said)."""
    text = str(exc)
    if len(text) > 4 * MAX_LINE:
        text = text[: 2 * MAX_LINE]  # before splitting: a huge message is not walked whole
    line = " ".join(text.split())
    cut = len(str(exc)) - len(text)
    if len(line) > MAX_LINE or cut:
        left = max(len(line) - MAX_LINE, 0) + cut
        line = f"{line[:MAX_LINE]}... ({left} characters cut)"
    return line


def check_finite(data: Any, path: str = "") -> None:
    """`InputError` naming the first NaN or inf in `data` (dicts, lists, numbers), or eq 21's
    penalty under a cost or objective key: the last guard of the rule that no result is printed
    as a non-finite number or an internal sentinel. Results say "no value" with None (never
    settles, a flagged grid point) before they get here."""
    if isinstance(data, dict):
        for key, value in data.items():
            check_finite(value, f"{path}.{key}" if path else str(key))
    elif isinstance(data, list | tuple):
        for i, value in enumerate(data):
            check_finite(value, f"{path}[{i}]")
    elif hasattr(data, "tolist") and not isinstance(data, int | float):
        check_finite(data.tolist(), path)
    elif isinstance(data, float) and not math.isfinite(data):
        raise InputError(
            f"the result is not finite at {path} ({data}): the scenario's values overflow"
            " float64 arithmetic"
        )
    elif isinstance(data, float) and _is_cost(path) and data >= INFEASIBLE_COST:
        raise InputError(
            f"the result at {path} is eq 21's penalty ({data:g}), not a cost: no feasible spring"
            " (K > 0 and K0 + K > 0) was reached"
        )


def _is_cost(path: str) -> bool:
    return any(word in path.lower() for word in ("cost", "objective"))


class ArgumentError(argparse.ArgumentTypeError, ValueError):
    """A bad option value; argparse prints its message after the option's name."""


def finite_float(text: str) -> float:
    """A finite real number (ASCII, as Python writes numbers)."""
    try:
        value = parse_number(text)
    except ValueError:
        raise ArgumentError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise ArgumentError(f"not finite: {text!r}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0."""
    value = finite_float(text)
    if value <= 0:
        raise ArgumentError(f"must be > 0: {text!r}")
    return value


#: The longest wait any timeout option takes (s): a day. Past it a run would hang for good.
MAX_TIMEOUT_S = 86400.0


def timeout_seconds(text: str) -> float:
    """A timeout in seconds: a finite number > 0, at most `MAX_TIMEOUT_S` (one day)."""
    value = positive_float(text)
    if value > MAX_TIMEOUT_S:
        raise ArgumentError(f"must be at most {MAX_TIMEOUT_S:g} s (a day): {text!r}")
    return value


def non_negative_float(text: str) -> float:
    """A finite number >= 0 (loads, non-idealities)."""
    value = finite_float(text)
    if value < 0:
        raise ArgumentError(f"must be >= 0: {text!r}")
    return value


def int_in(low: int, high: int = limits.COUNT_MAX, name: str = "") -> Callable[[str], int]:
    """An argument type: an integer in [low, high] in any notation ("1e6" is 1000000), the same
    parser as every count and seed (`pamjax._limits.parse_integer`); `name` (e.g. "protocol
    version") is said after the reason."""

    def parse(text: str) -> int:
        try:
            return limits.parse_integer(text, low, high)
        except ValueError as exc:
            raise ArgumentError(f"{exc}" + (f" (a {name})" if name else "")) from None

    parse.__name__ = name or "integer"
    return parse


#: A count of at least 1 (samples, points, steps, iterations, ...).
positive_int = int_in(1)
#: A count of at least 0.
non_negative_int = int_in(0)
#: A PRNG seed, as every entry point takes it: a u32 (what the firmware, numpy and JAX all take).
seed = int_in(0, limits.SEED_MAX, "seed, 0 to 2^32 - 1")

#: What matplotlib writes without extra software (no LaTeX for pgf, no AVIF plug-in).
PLOT_FORMATS = ("png", "pdf", "svg", "svgz", "eps", "ps", "jpg", "jpeg", "tif", "tiff", "webp")


def output_file(default_name: str | None = None, formats: tuple[str, ...] | None = PLOT_FORMATS):
    """An argument type for a file the command writes (`--plot`, `--write`, `--toml`), checked
    when the options are read, before any work: an existing directory or a path ending in "/"
    gets `default_name` inside it (refused without one); the extension must be one of `formats`
    (None: any); no existing part of the parent path may be a file, and its nearest existing
    directory must accept a new file (a test file made and deleted there). Returns the path."""

    def parse(text: str) -> str:
        if not text.strip():
            raise ArgumentError("empty path")
        path = Path(text)
        if text.endswith(("/", os.sep)) or path.is_dir():
            if default_name is None:
                raise ArgumentError(f"{text!r} is a directory; name a file")
            path = path / default_name
        if formats is not None and path.suffix.lower().lstrip(".") not in formats:
            shown = ", ".join("." + f for f in formats[:4]) + (", ..." if len(formats) > 4 else "")
            got = f"extension {path.suffix!r}" if path.suffix else "no extension"
            raise ArgumentError(f"{str(path)!r} has {got}; the format is named by one of {shown}")
        if path.is_dir():
            raise ArgumentError(f"{str(path)!r} is a directory")
        _check_writable(path)
        return str(path)

    return parse


def command_line() -> str:
    """The command as typed (`pamjax ARGS...`, shell-quoted): what a written record names."""
    return "pamjax " + " ".join(shlex.quote(a) for a in sys.argv[1:])


def add_plot_option(parser, default_name: str, what: str) -> None:
    """`--plot FILE.png`: the command's figure (`what`), its path checked before any work
    (`output_file`); a directory gets `default_name` inside it."""
    parser.add_argument(
        "--plot",
        type=output_file(default_name),
        metavar="FILE.png",
        help=f"{what} (a directory: DIR/{default_name})",
    )


def _check_writable(path: Path) -> None:
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise ArgumentError(f"cannot write {str(path)!r}: {str(parent)!r} is not a directory")
    try:
        with tempfile.TemporaryFile(dir=parent):
            pass
        if path.exists():
            with open(path, "ab"):
                pass
    except OSError as exc:
        raise ArgumentError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None


def write_output(what: str, write: Callable[[], Any]) -> Any:
    """`write()` (saving a plot or a file checked by `output_file`), its OSError a `RunFailed`
    naming `what` (the disk filled up or the directory went away during the run)."""
    try:
        return write()
    except OSError as exc:
        raise RunFailed(f"could not write {what}: {exc.strerror or exc}") from None
