"""Every notebook in notebooks/ runs top to bottom, is committed without outputs, and is current.

The kernel is this interpreter (`sys.executable -m ipykernel_launcher`), declared in a temporary
kernelspec directory, so the test works on a fresh clone whether or not a `python3` kernelspec is
installed or `python` on PATH is the venv's.
"""

import json
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest
from jupyter_client.kernelspec import KernelSpecManager
from jupyter_client.manager import KernelManager
from nbclient import NotebookClient

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"
PATHS = sorted(NOTEBOOKS.glob("*.ipynb"))
EXPECTED = (
    "01_reproduce_paper",
    "02_autodiff_vs_fdm",
    "03_sensitivity_and_robust_design",
    "04_rig_validation",
)


@pytest.fixture(scope="module")
def kernel_specs(tmp_path_factory):
    root = tmp_path_factory.mktemp("kernels")
    spec = root / "python3"
    spec.mkdir()
    argv = [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"]
    kernel = {"argv": argv, "display_name": "pamjax test kernel", "language": "python"}
    (spec / "kernel.json").write_text(json.dumps(kernel))
    return KernelSpecManager(kernel_dirs=[str(root)])


def test_the_expected_notebooks_exist():
    names = {p.stem for p in PATHS}
    assert set(EXPECTED) <= names, sorted(set(EXPECTED) - names)


def test_notebooks_are_generated_by_make_py():
    result = subprocess.run(
        [sys.executable, str(NOTEBOOKS / "_make.py"), "--check"], capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr


@pytest.mark.parametrize("path", PATHS, ids=[p.stem for p in PATHS])
def test_notebook_is_committed_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, path.name


@pytest.mark.parametrize("path", PATHS, ids=[p.stem for p in PATHS])
def test_notebook_runs_top_to_bottom(path, kernel_specs, tmp_path):
    nb = nbformat.read(path, as_version=4)
    km = KernelManager(kernel_name="python3", kernel_spec_manager=kernel_specs)
    client = NotebookClient(nb, km=km, timeout=300, resources={"metadata": {"path": str(tmp_path)}})
    # Raises CellExecutionError (with the cell and its traceback) on any error. The client does
    # not own a kernel manager it was given, so ask it to shut the kernel and channels down.
    client.execute(cleanup_kc=True)
    errors = [
        out
        for cell in nb.cells
        if cell.cell_type == "code"
        for out in cell.outputs
        if out.output_type == "error"
    ]
    assert errors == []
