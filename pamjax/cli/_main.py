"""Argument parsing, scenario assembly, output and exit codes shared by every subcommand.

Each subcommand lives in its own module with `register(subparsers, common)`, which adds a parser
built on `common` and sets `handler=run`, where `run(args, scenario) -> (data, text)`: `data` is
what `--json` prints (one JSON object), `text` what a person reads.

Exit codes: 0 done; 1 a run that failed or was aborted (`RunFailed`); 2 bad input or usage
(`InputError`, argparse errors): one line on stderr naming the bad value, no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import sys
from collections.abc import Sequence

from .._errors import InputError, RunFailed
from .._scenario import PRESETS, Scenario, load_toml, parse_assignment, preset

#: Subcommand modules, in the order `pamjax --help` lists them.
COMMAND_MODULES = (
    "_core",
    "_calibrate",
    "_optimize",
    "_reproduce",
    "_sensitivity",
    "_sweep",
    "_identify",
)


class _Parser(argparse.ArgumentParser):
    """argparse that raises InputError (exit 2, one line) instead of printing usage and exiting."""

    def error(self, message: str):
        raise InputError(f"{self.prog}: {message}")


def _common_options() -> argparse.ArgumentParser:
    common = _Parser(add_help=False)
    group = common.add_argument_group("scenario and output")
    group.add_argument(
        "--preset", default="paper", help=f"built-in scenario ({', '.join(PRESETS)})"
    )
    group.add_argument("--config", metavar="FILE.toml", help="scenario TOML applied on the preset")
    group.add_argument(
        "--set",
        dest="assignments",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override one field by its symbol (repeatable), e.g. --set C2=50",
    )
    group.add_argument("--json", action="store_true", help="print one JSON object to stdout")
    return common


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="pamjax", description="Design PAM + spring antagonistic joints.")
    from .. import __version__

    parser.add_argument("--version", action="version", version=f"pamjax {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="SUBCOMMAND", parser_class=_Parser)
    sub.required = True
    common = _common_options()
    for name in COMMAND_MODULES:
        importlib.import_module(f"{__package__}.{name}").register(sub, common)
    return parser


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    """The preset, then --config, then each --set, validated."""
    scenario = preset(args.preset)
    if args.config:
        scenario = load_toml(args.config, base=scenario)
    changes = dict(parse_assignment(text) for text in args.assignments)
    return scenario.replace(**changes) if changes else scenario


def _jsonable(value):
    """Replace non-finite floats by None so the output is strict JSON."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    return value


def main(argv: Sequence[str] | None = None) -> int:
    """Run `pamjax` with `argv` (default: sys.argv[1:]); returns the exit code."""
    from .._compile_cache import enable  # compiled programs kept between calls (see module)

    enable()
    try:
        args = build_parser().parse_args(argv)
        scenario = scenario_from_args(args)
        data, text = args.handler(args, scenario)
    except InputError as exc:
        print(f"pamjax: error: {exc}", file=sys.stderr)
        return 2
    except RunFailed as exc:
        print(f"pamjax: run failed: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("pamjax: interrupted", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(_jsonable(data), allow_nan=False))
    else:
        print(text)
    return 0
