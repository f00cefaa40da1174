#!/usr/bin/env bash
# Every performance figure in one run (docs/performance.md): the engine's kernel and sweeps side
# by side with the straightforward kernel, the app (launch, frame rate, stalls), and the wall time
# of every figure (the paper's and the models') with the time of each.
#   benchmarks/run.sh           (about 2 minutes; PYTHON=... to use another interpreter)
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-.venv/bin/python}
export QT_QPA_PLATFORM=${QT_QPA_PLATFORM:-offscreen}
echo "== engine"
"$PY" benchmarks/bench_engine.py
echo "== the model zoo's kernels beside the VDR-TCA's"
"$PY" benchmarks/bench_models.py --quick
echo "== local measurements: detectors, tiles, records beside the kernel"
"$PY" benchmarks/bench_detectors.py --quick
echo "== the ensemble kernel (64 rings in a word) beside the scalar one, and where a word pays"
"$PY" benchmarks/bench_ensemble.py --quick
echo "== a phase diagram on 1 and 2 threads and Dask workers, and the 64-core estimate"
"$PY" benchmarks/bench_phase.py
echo "== app"
"$PY" benchmarks/bench_gui.py 2> >(grep -v propagateSizeHints >&2)
echo "== vdrgui figure --all (the paper's parameters, warm Numba cache), on the scalar kernel, then auto"
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
"$PY" -m vdrgui figure tx-normal --out "$out" > /dev/null 2>&1  # loads or compiles the kernels
"$PY" -m vdrgui figure --all --kernel scalar --out "$out" 2> >(grep -v propagateSizeHints >&2) | tail -1
rm -rf "${out:?}"/*
"$PY" -m vdrgui figure --all --out "$out" 2> >(grep -v propagateSizeHints >&2)
