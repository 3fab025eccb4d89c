#!/usr/bin/env bash
# A GPU session in one call (the wheels in wheels/ carried with it, see bench/gpu_run.sh): batched ipm on random
# R3M2 and R3M1 tasks (20 nodes, loads 0-15 kg). JSON to $OUT (the card, e.g. h100, in the file name), each file
# written as it goes.
# Usage: bash bench/gpu_all.sh MODE SLOTS RUNS SIZES...   e.g.
#   bash bench/gpu_all.sh continuous 1024 1 8192      (1024 slots working through a queue of 8192 tasks)
#   bash bench/gpu_all.sh vmap 0 2 1 64 1024           (lock-step; RUNS 2 times the second run after compile)
#   bash bench/gpu_all.sh parts 0 0 1024                (where one batched iteration of 1024 members spends its time)
# Each batch shape compiles anew (~70 s R3M2, ~120 s R3M1 on the H100): keep one call under 10 minutes.
# ROBOTS (default "r3m2 r3m1"), LIMIT (seconds per robot, default 280) and ACC_ITER (IPMOptions.acceptable_iter,
# default 0; its value is added to the file name when set), BATCH_F and BATCH_T (IPMOptions.batch_factorizations and
# batch_trials, default: the lock-step default 1, 0 = no limit; added to the file name when set) and EFFORT (the tasks' effort weights in s,
# solved in turn after one compile, e.g. "0 1e-3"; default 0 = pure minimum time; added to the file name when set)
# and HESSIAN (IPMOptions.hessian, default exact) and JACOBIAN (IPMOptions.jacobian, default forward; each added to
# the file name when set) may be set in the environment; so may CACHE (the cache folder, default /tmp/jaxocp-xla: a
# new one compiles anew), SET (more IPMOptions fields, e.g. "kappa_eps=100"; added to the file name) and NOTE
# (a word added to the file names, e.g. for a run under other XLA_FLAGS).
set -uo pipefail
out=${OUT:-bench/results}
mode=$1; slots=$2; runs=$3; shift 3
sizes=${*:-1 64 1024 8192}
python -m pip install --no-deps -q wheels/*.whl 2>&1 | grep -v WARNING | tail -3
export JAXOCP_MJCF_DIR=$PWD/mjcf PYTHONPATH=$PWD JAXOCP_CACHE_DIR=${CACHE:-/tmp/jaxocp-xla}
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
card=$(nvidia-smi --query-gpu=name --format=csv,noheader | head -1 | grep -o -i "h100\|h200\|a100" | tr A-Z a-z)
python -c "import jax; print(jax.__version__, jax.devices())"
quiet() { grep -v -i "constant fold\|slow_operation\|dynamic-slice\|necessarily a bug\|XLA_FLAGS\|operation took\|^$"; }
for robot in ${ROBOTS:-r3m2 r3m1}; do
  if [ "$mode" = parts ]; then  # one batched iteration by parts (bench/bench_ipm_parts.py), SIZES as batch sizes
    timeout "${LIMIT:-280}" python bench/bench_ipm_parts.py --robot "$robot" --batch $sizes \
      --out "$out/ipm_parts_${robot}_gpu_${card:-gpu}_${sizes// /_}.json" 2>&1 | quiet
    continue
  fi
  tag=$mode; [ "$mode" = continuous ] && tag=continuous$slots
  [ "${ACC_ITER:-0}" != 0 ] && tag=${tag}_acc${ACC_ITER}
  budgets=()
  [ -n "${BATCH_F:-}" ] && budgets+=(--batch-factorizations "$BATCH_F")
  [ -n "${BATCH_T:-}" ] && budgets+=(--batch-trials "$BATCH_T")
  [ -n "${BATCH_F:-}${BATCH_T:-}" ] && tag=${tag}_f${BATCH_F:-d}t${BATCH_T:-d}
  [ "${EFFORT:-0}" != 0 ] && { effort=${EFFORT// /_}; tag=${tag}_effort${effort//-/}; }
  [ "${HESSIAN:-exact}" != exact ] && tag=${tag}_hess${HESSIAN}
  [ "${JACOBIAN:-forward}" != forward ] && tag=${tag}_jac${JACOBIAN}
  [ -n "${SET:-}" ] && { set_tag=${SET//[=,.]/}; tag=${tag}_${set_tag//_/}; }
  [ -n "${NOTE:-}" ] && tag=${tag}_${NOTE}
  timeout "${LIMIT:-280}" python bench/bench_ipm_batch.py --robot "$robot" --sizes $sizes --batch-mode "$mode" \
    --slots "${slots/#0/64}" --runs "$runs" --acceptable-iter "${ACC_ITER:-0}" \
    "${budgets[@]}" --effort-weight ${EFFORT:-0} --hessian "${HESSIAN:-exact}" --jacobian "${JACOBIAN:-forward}" --set "${SET:-}" \
    --out "$out/ipm_batch_${robot}_gpu_${card:-gpu}_${tag}_${sizes// /_}.json" 2>&1 | quiet
done
