"""Run every notebook top to bottom on this interpreter's kernel, outputs kept in a copy.

    python notebooks/_run.py [OUT_DIR]     # default results/notebooks/; `make notebooks` runs it

Each notebook in notebooks/ is executed with nbclient on a kernel that is this interpreter
(`sys.executable -m ipykernel_launcher`, declared in a temporary kernelspec directory, so no
`python3` kernelspec need be installed) and written with its outputs to OUT_DIR/NAME.ipynb; the
committed notebooks stay without outputs. Exit 1 naming the first notebook whose cell failed.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

import nbformat
from jupyter_client.kernelspec import KernelSpecManager
from jupyter_client.manager import KernelManager
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError

HERE = Path(__file__).resolve().parent


def run(out: Path) -> int:
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as kernels:
        spec = Path(kernels) / "python3"
        spec.mkdir()
        argv = [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"]
        kernel = {"argv": argv, "display_name": "pamjax", "language": "python"}
        (spec / "kernel.json").write_text(json.dumps(kernel))
        specs = KernelSpecManager(kernel_dirs=[kernels])
        for path in sorted(HERE.glob("*.ipynb")):
            print(f"notebooks: running {path.name} ...", flush=True)
            nb = nbformat.read(path, as_version=4)
            km = KernelManager(kernel_name="python3", kernel_spec_manager=specs)
            work = out / path.stem
            work.mkdir(exist_ok=True)
            client = NotebookClient(
                nb, km=km, timeout=600, resources={"metadata": {"path": str(work)}}
            )
            try:
                client.execute(cleanup_kc=True)
            except CellExecutionError as exc:
                print(f"notebooks: {path.name} failed: {str(exc).splitlines()[0]}", file=sys.stderr)
                return 1
            nbformat.write(nb, out / path.name)
            print(f"notebooks: wrote {out / path.name}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(run(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("results/notebooks")))
