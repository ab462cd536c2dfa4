"""The README's paper-vs-pamjax table, generated from a `pamjax reproduce` report.json.

    python -m pamjax._report_readme --readme-table results/paper/report.json
    python -m pamjax._report_readme --readme-table results/paper/report.json --update README.md

The first prints the markdown table; the second rewrites only the part of README.md between
`README_BEGIN` and `README_END`, so no number in the README's comparison is typed by hand. (A
module of its own, not `pamjax._report`, because `import pamjax` already imports that one and
`python -m` would then run it twice.)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ._errors import InputError
from ._report import load_report
from ._report_markdown import readme_table

#: The README block that `--update` rewrites.
README_BEGIN = "<!-- BEGIN GENERATED: comparison -->"
README_END = "<!-- END GENERATED: comparison -->"


def update_readme(path: str | Path, table: str) -> None:
    """Replace the text between README_BEGIN and README_END in `path` by `table`."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    head, sep, rest = text.partition(README_BEGIN)
    _, sep2, tail = rest.partition(README_END)
    if not sep or not sep2:
        raise InputError(f"{path} has no {README_BEGIN} ... {README_END} block")
    path.write_text(f"{head}{README_BEGIN}\n{table}\n{README_END}{tail}")


def main(argv: list[str] | None = None) -> int:
    """`python -m pamjax._report_readme --readme-table DIR/report.json [--update README.md]`."""
    parser = argparse.ArgumentParser(prog="python -m pamjax._report_readme")
    parser.add_argument("--readme-table", metavar="REPORT.json", required=True)
    parser.add_argument("--update", metavar="README.md", help="rewrite its generated block")
    args = parser.parse_args(argv)
    try:
        table = readme_table(load_report(args.readme_table))
        if args.update:
            update_readme(args.update, table)
        else:
            print(table)
    except InputError as exc:
        print(f"pamjax: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
