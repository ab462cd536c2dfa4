"""`pamjax SUBCOMMAND`: the parser built from the subcommand modules, and the entry point `main`.

Each subcommand module has `register(subparsers, common)`, which adds its parser (built on the
`common` parent: the scenario options and `--json`, see `_common`) and sets `handler=run`, where
`run(args, scenario) -> (data, text)`: `data` is what `--json` prints (one JSON object), `text`
what a person reads. A subcommand whose parser does not take `common` gets `scenario=None`.
To add a subcommand, write its module and add its name to `COMMAND_MODULES`.

Exit codes (`_common.exit_code`): 0 done; 1 a run that failed or was aborted (`RunFailed`, an
interrupt); 2 bad input or usage (`InputError`, argparse errors): one line on stderr naming the bad
value. No result reaches stdout with a NaN or inf in it (`_common.check_finite`).
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Sequence

from .._version import __version__
from ._common import (
    Parser,
    add_json_option,
    add_scenario_options,
    check_finite,
    emit,
    exit_code,
    interrupts,
    scenario_from_args,
    to_json,
)

#: Subcommand modules, in the order `pamjax --help` lists them.
COMMAND_MODULES = (
    "_simulate",
    "_calibrate",
    "_optimize",
    "_grad_check",
    "_reproduce",
    "_sensitivity",
    "_sweep",
    "_identify",
    "_readings",
)


def common_options() -> argparse.ArgumentParser:
    """The parent parser of every subcommand that reads a scenario: its options and --json."""
    common = Parser(add_help=False)
    group = common.add_argument_group("scenario and output")
    add_scenario_options(group)
    add_json_option(group)
    return common


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="pamjax", description="Design PAM + spring antagonistic joints.")
    parser.add_argument("--version", action="version", version=f"pamjax {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="SUBCOMMAND", parser_class=Parser)
    sub.required = True
    common = common_options()
    for name in COMMAND_MODULES:
        importlib.import_module(f"{__package__}.{name}").register(sub, common)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run `pamjax` with `argv` (default: sys.argv[1:]); returns the exit code. Ctrl-C, SIGTERM
    and SIGHUP end it with exit 1 and one line (`_common.interrupts`)."""
    from .._compile_cache import enable  # compiled programs kept between calls (see module)

    enable()
    with interrupts():
        return exit_code("pamjax", lambda: _run(argv))


def _run(argv: Sequence[str] | None) -> int:
    args = build_parser().parse_args(argv)
    scenario = scenario_from_args(args) if hasattr(args, "preset") else None
    data, text = args.handler(args, scenario)
    check_finite(data)
    emit(to_json(data) if args.json else text)
    return 0
