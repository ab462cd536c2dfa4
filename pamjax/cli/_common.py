"""The plumbing every command-line entry point shares: parser, scenario options, types, exit codes.

- `Parser`: argparse that raises `InputError` (exit 2, one line on stderr) instead of printing its
  usage and exiting;
- `add_scenario_options` / `scenario_from_args`: the `--preset`, `--config FILE.toml` and repeatable
  `--set NAME=VALUE` group, and the scenario it names (preset, then the file, then each --set);
- `add_json_option` and `to_json` (strict JSON, from `pamjax._output`);
- argument types (`finite_float`, `positive_float`, `positive_int`, `non_negative_int`,
  `non_negative_float`, `int_in`, `seed`) that name the bad value, and the options several
  commands share (`add_seed_option`, `add_values_option`);
- `exit_code(prog, run)`: the exit-code rule, 0 done, 1 a run that failed or was interrupted
  (`RunFailed`, Ctrl-C; or stdout closed by its reader, silently), 2 bad input (`InputError`),
  each with one line on stderr, never a traceback.

`pamjax SUBCOMMAND` (`pamjax.cli._main`) is built from these; so are the other entry points.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable

from .._config import PRESETS, load_toml, parse_assignment, preset
from .._errors import InputError, RunFailed
from .._output import to_json as to_json
from .._ranges import check_ranges, warning_line
from .._scenario import Scenario


class Parser(argparse.ArgumentParser):
    """argparse that raises InputError (exit 2, one line) instead of printing usage and exiting."""

    def error(self, message: str):
        raise InputError(f"{self.prog}: {message}")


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


def add_json_option(parser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object to stdout")


def add_seed_option(parser, what: str) -> None:
    """`--seed S` (an integer in [0, 2^32), default 0): the PRNG seed of `what`."""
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
        print(f"pamjax: {line}", file=sys.stderr)
    return scenario


def exit_code(prog: str, run: Callable[[], int]) -> int:
    """`run()`'s exit code, or 2 for `InputError` and 1 for `RunFailed` or Ctrl-C, with one line
    on stderr (`PROG: error: ...`, `PROG: run failed: ...`, `PROG: interrupted`)."""
    try:
        return run()
    except InputError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except RunFailed as exc:
        print(f"{prog}: run failed: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 1
    except BrokenPipeError:  # whoever read stdout went away (`pamjax ... | head -1`)
        # Point stdout at /dev/null so the interpreter's last flush does not fail a second time.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1


def finite_float(text: str) -> float:
    """A finite real number."""
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"not finite: {text!r}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0."""
    value = finite_float(text)
    if value <= 0:
        raise ValueError(f"must be > 0: {text!r}")
    return value


def _integer(text: str, minimum: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise ValueError(f"not an integer: {text!r}") from None
    if value < minimum:
        raise ValueError(f"must be >= {minimum}: {text!r}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1."""
    return _integer(text, 1)


def non_negative_int(text: str) -> int:
    """An integer >= 0 (seeds)."""
    return _integer(text, 0)


# argparse shows the function name in "invalid <name> value" messages.
finite_float.__name__ = "number"
positive_float.__name__ = "positive number"
positive_int.__name__ = "positive integer"
non_negative_int.__name__ = "integer >= 0"


def non_negative_float(text: str) -> float:
    """A finite number >= 0 (loads, non-idealities)."""
    value = finite_float(text)
    if value < 0:
        raise ValueError(f"must be >= 0: {text!r}")
    return value


non_negative_float.__name__ = "number >= 0"


def int_in(low: int, high: int, name: str) -> Callable[[str], int]:
    """An argument type: an integer in [low, high]; argparse calls it `name`."""

    def parse(text: str) -> int:
        value = _integer(text, low)
        if value > high:
            raise ValueError(f"must be <= {high}: {text!r}")
        return value

    parse.__name__ = name
    return parse


#: A PRNG seed, as every entry point takes it: a u32 (what the firmware, numpy and JAX all take).
seed = int_in(0, 2**32 - 1, "seed (0 to 2^32 - 1)")
