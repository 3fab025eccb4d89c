#!/usr/bin/env bash
# One GPU call: install the carried cp312 wheels (no network there), then run the batched-ipm benchmark.
# Usage (on the device machine): bash bench/gpu_run.sh ROBOT EFFORT SIZES...   (JSON to $OUT, else bench/results)
# The wheels (cp312, manylinux), fetched here into wheels/ (gitignored) and carried with the call:
#   pip download --only-binary=:all: --python-version 3.12 --platform manylinux_2_28_x86_64 \
#     --platform manylinux2014_x86_64 --platform manylinux_2_17_x86_64 --platform any --no-deps -d wheels \
#     mujoco==4.1.0 mujoco-core==4.1.0 mujoco-studio==4.1.0 mujoco-studio-wasm==4.1.0 mujoco-mjx==4.1.0 \
#     jaxopt==0.8.5 optax==0.2.9 fmpy==0.3.32 cyipopt-wheels flatbuffers glfw pyopengl websockets absl-py etils \
#     trimesh importlib_resources zipp fsspec
set -uo pipefail
robot=$1; effort=$2; shift 2
out=${OUT:-bench/results}
python -m pip install --no-deps -q wheels/*.whl 2>&1 | grep -v WARNING | tail -3
export JAXOCP_MJCF_DIR=$PWD/mjcf PYTHONPATH=$PWD JAXOCP_CACHE_DIR=/tmp/jaxocp-xla
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
python -c "import jax; print(jax.__version__, jax.devices())"
python bench/bench_ipm_batch.py --robot "$robot" --effort-weight "$effort" --sizes "$@" \
  --out "$out/ipm_batch_${robot}_mjx_effort${effort}_gpu.json"
