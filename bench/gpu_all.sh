#!/usr/bin/env bash
# The whole GPU session in one call: R3M2 and R3M1 batched ipm (20 nodes, random tasks, loads 0-15 kg) at
# batch 1, 64, 1024, 8192, then the ipm robustness sets. JSON to $OUT (each file written as it goes).
set -uo pipefail
out=${OUT:-bench/results}
python -m pip install --no-deps -q wheels/*.whl 2>&1 | grep -v WARNING | tail -3
export JAXOCP_MJCF_DIR=$PWD/mjcf PYTHONPATH=$PWD JAXOCP_CACHE_DIR=/tmp/jaxocp-xla
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
python -c "import jax; print(jax.__version__, jax.devices())"
timeout 280 python bench/bench_ipm_batch.py --robot r3m2 --sizes 1 64 1024 8192 --out "$out/ipm_batch_r3m2_gpu.json"
timeout 280 python bench/bench_ipm_batch.py --robot r3m1 --sizes 1 64 1024 8192 --out "$out/ipm_batch_r3m1_gpu.json"
