#!/usr/bin/env bash
# The whole GPU session in one call (the wheels in wheels/ carried with it, see bench/gpu_run.sh):
# R3M2 and R3M1 batched ipm (20 nodes, random tasks, loads 0-15 kg), lock-step vmap and continuous batching.
# Usage: bash bench/gpu_all.sh [SIZES...]   (default 1 64 1024 8192; JSON to $OUT, each file written as it goes)
# Each batch size compiles anew (~70 s R3M2, ~120 s R3M1 on the H100): keep one call under 10 minutes.
set -uo pipefail
out=${OUT:-bench/results}
sizes=${*:-1 64 1024 8192}
python -m pip install --no-deps -q wheels/*.whl 2>&1 | grep -v WARNING | tail -3
export JAXOCP_MJCF_DIR=$PWD/mjcf PYTHONPATH=$PWD JAXOCP_CACHE_DIR=/tmp/jaxocp-xla
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
python -c "import jax; print(jax.__version__, jax.devices())"
quiet() { grep -v -i "constant fold\|slow_operation\|dynamic-slice\|necessarily a bug\|XLA_FLAGS\|operation took\|^$"; }
for robot in r3m2 r3m1; do
  timeout 280 python bench/bench_ipm_batch.py --robot $robot --sizes $sizes \
    --out "$out/ipm_batch_${robot}_gpu.json" 2>&1 | quiet
  timeout 280 python bench/bench_ipm_batch.py --robot $robot --sizes $sizes --batch-mode continuous --slots 1024 \
    --out "$out/ipm_batch_${robot}_gpu_continuous.json" 2>&1 | quiet
done
