#!/usr/bin/env bash
# Prepared GPU check (issue 6): the benchmark shell on the CUDA platform at about 7e3 and 3e4 beads,
# single, mixed and double precision, plus the CPU platform on the same machine for a side-by-side
# ratio; LAMMPS too when it can be started there.  Record the card (nvidia-smi's name) with the
# figures in docs/performance.md.  Needs the package installed (pip install -e .) and a CUDA
# build of OpenMM (the pip wheel ships the CUDA platform; it loads when the driver is there).
# About 2 minutes.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python}
nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader || true
$PY -c "import openmm; print('OpenMM', openmm.__version__, [openmm.Platform.getPlatform(i).getName() for i in range(openmm.Platform.getNumPlatforms())]); print(openmm.Platform.getPluginLoadFailures())"
LMP=--no-lammps
$PY -c "import sys; sys.path.insert(0, 'scripts'); import lammps_model; sys.exit(1 if lammps_model.lammps_available() else 0)" && LMP=""
mkdir -p "${OUT:-out}"
$PY scripts/bench_throughput.py --sizes 7308,30000 --steps 2000 --repeats 3 --threads 1,2 \
    --platforms CPU,CUDA --precisions single,mixed,double --no-driver $LMP --csv "${OUT:-out}/bench_cuda.csv"
