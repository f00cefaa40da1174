#!/usr/bin/env bash
# End-to-end check of sweeps on Dask distributed over TCP, as a user runs them: a `dask scheduler`
# on 127.0.0.1, two `dask worker` processes (one thread each, NUMBA_NUM_THREADS=1), the same sweep
# with `vdr-tca sweep --scheduler tcp://127.0.0.1:PORT` and on the local threads, and the two CSVs
# compared byte for byte (cmp). Everything it starts is stopped on exit (trap), whatever happens.
#
# Usage: scripts/dask-e2e.sh [--port PORT] [--keep DIR]
#   --port PORT  the scheduler's port (default: a free one)
#   --keep DIR   keep the CSVs, their sidecars and the Dask logs in DIR (default: a temporary folder,
#                removed at the end)
# Needs the [dask] extra in the venv (scripts/setup.sh --test installs it; $VDR_VENV: another venv).
# Exit code 0: identical; 1: they differ or something failed (the Dask logs are printed).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${VDR_VENV:-$here/.venv}"
bin="$venv/bin"
port=""
keep=""
while [ $# -gt 0 ]; do
  case "$1" in
    --port) port="${2:?--port: expected a value}"; shift 2 ;;
    --keep) keep="${2:?--keep: expected a value}"; shift 2 ;;
    *) echo "usage: scripts/dask-e2e.sh [--port PORT] [--keep DIR]" >&2; exit 2 ;;
  esac
done
for program in python dask vdr-tca; do
  if [ ! -x "$bin/$program" ]; then
    echo "dask-e2e: $bin/$program missing: run scripts/setup.sh --test (the [dask] extra)" >&2
    exit 1
  fi
done
if [ -z "$port" ]; then
  port="$("$bin/python" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
fi
address="tcp://127.0.0.1:$port"
if [ -n "$keep" ]; then
  mkdir -p "$keep"
  work="$(cd "$keep" && pwd)"
else
  work="$(mktemp -d)"
fi

set -m  # each background program its own process group: stopped with its children (nannies, workers)
pids=()
cleanup() {
  local status=$?
  set +e
  for pid in "${pids[@]}"; do kill -TERM -- "-$pid" 2>/dev/null; done
  for _ in $(seq 50); do  # up to 5 s for a clean shutdown, then SIGKILL
    local alive=0
    for pid in "${pids[@]}"; do kill -0 -- "-$pid" 2>/dev/null && alive=1; done
    [ "$alive" = 0 ] && break
    sleep 0.1
  done
  for pid in "${pids[@]}"; do kill -KILL -- "-$pid" 2>/dev/null; done
  wait 2>/dev/null
  if [ "$status" != 0 ]; then
    for log in "$work"/*.log; do [ -f "$log" ] && { echo "--- $log"; tail -n 20 "$log"; }; done >&2
  fi
  [ -z "$keep" ] && rm -rf "$work"
  exit "$status"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

"$bin/dask" scheduler --host 127.0.0.1 --port "$port" --no-dashboard >"$work/scheduler.log" 2>&1 &
pids+=($!)
for i in 1 2; do
  NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 \
    "$bin/dask" worker "$address" --nthreads 1 --nworkers 1 --no-dashboard --name "e2e-$i" \
    >"$work/worker$i.log" 2>&1 &
  pids+=($!)
done
"$bin/python" - "$address" "${pids[@]}" <<'EOF'
import os, sys, time
from distributed import Client

address, pids = sys.argv[1], [int(p) for p in sys.argv[2:]]
def alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:  # an exited child not reaped yet is a zombie (Linux's /proc; elsewhere: alive)
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return True
def check_alive():  # a scheduler that cannot listen, a worker that failed: say so at once
    for pid, name in zip(pids, ["the scheduler", "worker 1", "worker 2"]):
        if not alive(pid):
            raise SystemExit(f"dask-e2e: {name} exited (see its log)")
t0 = time.monotonic()
client = None
while client is None or len(client.nthreads()) < 2:
    check_alive()
    if time.monotonic() - t0 > 120:
        raise SystemExit(f"dask-e2e: no scheduler with 2 workers at {address} after 120 s")
    if client is None:
        try:
            client = Client(address, timeout=2, set_as_default=False)
        except OSError:
            pass
    time.sleep(0.2)
client.close()
EOF
echo "dask-e2e: scheduler $address with 2 workers (one thread each)"

sweep=(sweep --cells 200 --densities 0.05:0.8:8 --replicas 2 --transient 200 --steps 2000 --p0 0.5 --p 0.1
       --family "p=0.1,0.6")
t0=$(date +%s.%N)
"$bin/vdr-tca" "${sweep[@]}" --scheduler "$address" --out "$work/A.csv"
t1=$(date +%s.%N)
"$bin/vdr-tca" "${sweep[@]}" --out "$work/B.csv"
t2=$(date +%s.%N)
backend="$("$bin/python" -c 'import json, sys; d = json.load(open(sys.argv[1])); print(d["backend"], d["workers"])' "$work/A.json")"
rows=$(( $(wc -l <"$work/A.csv") - 1 ))
timing="$(awk -v a="$t0" -v b="$t1" -v c="$t2" 'BEGIN { printf "Dask %.1f s, local threads %.1f s", b - a, c - b }')"
if cmp "$work/A.csv" "$work/B.csv"; then
  echo "dask-e2e: identical: A.csv (--scheduler $address; sidecar backend, workers: $backend) and B.csv (local threads): $rows rows, $(wc -c <"$work/A.csv") bytes ($timing)"
  [ -n "$keep" ] && echo "dask-e2e: kept in $work"
  exit 0
fi
echo "dask-e2e: DIFFERENT: $work/A.csv (Dask) and $work/B.csv (threads)" >&2
exit 1
