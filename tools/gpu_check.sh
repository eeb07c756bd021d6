#!/usr/bin/env bash
# The whole GPU check in one short call of the device machine (Python 3.12, no package registry):
#   here, once:   bash ../shared/tools/gpu-wheels.sh          (taichi cp312 wheel + dill, colorama into .whl/)
#   device run:   bash tools/gpu_check.sh                     (carry: [".whl"]; figures in $OUT/gpu_check.txt)
# It installs the wheels, runs the CUDA-marked tests, the prefix-sum tests, the neighbour-grid and SPH-rates tests
# (f64 and f32) on CUDA, and the gravity benchmarks on CUDA.
set -u
OUT=${OUT:-/tmp/gpu_check}
mkdir -p "$OUT"
python3 -m pip install -q --no-index --no-deps --target /tmp/site .whl/*.whl
export PYTHONPATH=/tmp/site:$PWD
{
  nvidia-smi -L
  python3 -m pytest -q -m cuda tests/test_cuda.py 2>&1 | tail -5
  TAICHI_SPH_ARCH=cuda python3 -m pytest -q tests/test_reduce.py 2>&1 | tail -3  # the blocked prefix sum on the GPU
  for prec in f64 f32; do  # the neighbour grid against brute force (its device median, levels); SPH's rates
    TAICHI_SPH_ARCH=cuda TAICHI_SPH_PRECISION=$prec timeout 300 python3 -m pytest -q tests/test_neighbours.py tests/test_hydro.py -k "not sod" 2>&1 | tail -3
  done
  python3 tools/bench_gravity.py --arch cuda --precision f32 --n 32768 131072 1048576 --repeats 2
  python3 tools/bench_gravity.py --arch cuda --precision f64 --n 32768 131072 --repeats 2
} > "$OUT/gpu_check.txt" 2>&1
cat "$OUT/gpu_check.txt"
