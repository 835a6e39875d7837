"""examples/: each notebook runs from top to bottom in a kernel of this Python (nbclient, ipykernel),
and the numbers it prints are those of the run folder it made, read here without the package."""

import json
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_quickstart_notebook_is_stored_without_outputs():
    nbformat = pytest.importorskip(
        "nbformat", reason="nbclient is in the test extra: pip install -e '.[test]'"
    )
    nb = nbformat.read(EXAMPLES / "quickstart.ipynb", as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(not c.outputs and c.execution_count is None for c in code)


def test_quickstart_notebook_runs_and_prints_the_runs_numbers(tmp_path):
    nbformat = pytest.importorskip(
        "nbformat", reason="nbclient is in the test extra: pip install -e '.[test]'"
    )
    nbclient = pytest.importorskip(
        "nbclient", reason="nbclient is in the test extra: pip install -e '.[test]'"
    )
    pytest.importorskip("ipykernel", reason="ipykernel is in the test extra: pip install -e '.[test]'")
    from jupyter_client.kernelspec import KernelSpecManager
    from jupyter_client.manager import KernelManager

    nb = nbformat.read(EXAMPLES / "quickstart.ipynb", as_version=4)
    # the kernel is this Python (the venv's), whatever kernels the machine has installed
    spec = tmp_path / "kernels" / "this-python"
    spec.mkdir(parents=True)
    argv = [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"]
    (spec / "kernel.json").write_text(
        json.dumps({"argv": argv, "display_name": "this", "language": "python"})
    )
    ksm = KernelSpecManager(kernel_dirs=[str(spec.parent)], ensure_native_kernel=False)
    km = KernelManager(kernel_name="this-python", kernel_spec_manager=ksm)
    assert km.kernel_spec.argv[0] == sys.executable
    client = nbclient.NotebookClient(
        nb, km=km, timeout=300, resources={"metadata": {"path": str(tmp_path)}}, allow_errors=False
    )
    client.execute()  # raises CellExecutionError on the first cell that fails
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert not [o for o in cell.outputs if o.output_type == "error"]
    text = "".join(o.get("text", "") for o in nb.cells[-1].outputs if o.output_type == "stream")
    frames = int(re.search(r"frames: (\d+)", text).group(1))
    last = float(re.search(r"last L/L0: ([0-9.]+)", text).group(1))

    run = tmp_path / "runs" / "quickstart"
    from mdtraj.formats import DCDTrajectoryFile

    with DCDTrajectoryFile(str(run / "trajectory.dcd")) as fh:
        assert frames == len(fh) > 5
    report = pd.read_csv(run / "report.csv")
    assert last == pytest.approx(report["L_over_L0"].iloc[-1], abs=1e-10)
    assert 0.94 < last <= 0.951
    assert np.isfinite(report["F_wall"]).all()
    assert (run / "modes.csv").exists()  # the notebook's run.modes computed and cached it
