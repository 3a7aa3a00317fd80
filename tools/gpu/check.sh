#!/usr/bin/env bash
# The training stack on one GPU in under 10 minutes, from the repository root (docs/benchmarks.md, "GPU"):
#   bash tools/gpu/check.sh                          # needs a visible CUDA device and .venv (or PYTHON=...)
#   JEDI_GPU_CHECK_CPU=1 bash tools/gpu/check.sh     # the same parts on CPU at tiny sizes (tests/test_gpu_check.py)
# (a) `jedi fit --config configs/debug.yaml` on the GPU; (b) tools.bench.train_steps --variants jedi,pixel_diffusion in
# 32-true and in bf16-mixed; (c) configs/jedi.yaml for two epochs, the first shortened (20 updates per phase,
# 500-1000 random env steps), the second a steady-state one (400 + 400 + 400 updates, 100 env steps); then
# tools.gpu.summary: the projected hours of the 1000-epoch run, the peak GPU memory and how many runs
# one 80 GB GPU holds. Each part runs under `timeout` (on the GPU; the CPU dry run has no limits); everything goes
# to ${OUT:-runs/gpu_check}: <part>.log, debug/ and epoch/ (run directories), bench_fp32.json, bench_bf16.json,
# summary.json, env.txt.
# Exit status: 2 without CUDA, 1 if any part failed (each named on one line), 0 otherwise.
set -uo pipefail
cd "$(dirname "$0")/../.."

OUT_DIR="${OUT:-runs/gpu_check}"
PY="${PYTHON:-.venv/bin/python}"
CPU="${JEDI_GPU_CHECK_CPU:-0}"
FAILED=()

if [[ "$CPU" == 1 ]]; then  # tiny sizes: the parts' machinery, not their figures; no time limits (they are the GPU's)
  LIMITS=0 ACCEL=cpu DEBUG_CONFIG=tests/training/tiny_catch.yaml FULL_CONFIG=tests/training/tiny_catch.yaml
  BENCH_ARGS=(--variants jedi --steps wm_update_s --repeats 1 --no-memory)
  EPOCH_ARGS=()
else
  LIMITS=1 ACCEL=gpu DEBUG_CONFIG=configs/debug.yaml FULL_CONFIG=configs/jedi.yaml
  BENCH_ARGS=(--variants jedi,pixel_diffusion --repeats 3)
  EPOCH_ARGS=(--data.phases.dynamics.first_epoch_steps 20 --data.phases.reward_end.first_epoch_steps 20
              --data.phases.actor_critic.first_epoch_steps 20 --collector.first_epoch_min_steps 500
              --collector.first_epoch_max_steps 1000 --collector.first_epoch_min_rewards 1)
  if ! command -v "$PY" >/dev/null; then
    echo "gpu_check: error: no python at $PY (set PYTHON=...)" >&2
    exit 2
  fi
  if ! "$PY" -c 'import sys, torch; sys.exit(0 if torch.cuda.is_available() else 1)' 2>/dev/null; then
    echo "gpu_check: error: no CUDA device visible to $PY (torch.cuda.is_available() is false); JEDI_GPU_CHECK_CPU=1 runs the CPU dry run" >&2
    exit 2
  fi
fi
rm -rf "$OUT_DIR/debug" "$OUT_DIR/epoch"
mkdir -p "$OUT_DIR"
"$PY" -c 'import torch; print("torch", torch.__version__, "cuda", torch.version.cuda,
                              torch.cuda.get_device_name() if torch.cuda.is_available() else "cpu")' > "$OUT_DIR/env.txt" 2>&1
command -v nvidia-smi >/dev/null && nvidia-smi >> "$OUT_DIR/env.txt" 2>&1

part() {  # part NAME SECONDS COMMAND...: COMMAND under `timeout` (its process group), output to the terminal and NAME.log
  local name=$1 limit=$2
  shift 2
  local start=$SECONDS
  [[ $LIMITS == 1 ]] || limit=0  # `timeout 0`: no limit (the CPU dry run takes what this CPU needs)
  echo "gpu_check: $name ($([[ $limit == 0 ]] && echo "no time limit" || echo "at most ${limit}s")): $*"
  timeout --kill-after=10 "$limit" "$@" 2>&1 | tee "$OUT_DIR/$name.log"
  local rc=${PIPESTATUS[0]}
  echo "gpu_check: $name exited $rc after $((SECONDS - start))s"
  [[ $rc == 0 ]] || FAILED+=("$name (exit $rc$([[ $rc == 124 || $rc == 137 ]] && echo ", timed out after ${limit}s"))")
}

part debug 100 "$PY" -m jedi fit --config "$DEBUG_CONFIG" --trainer.accelerator "$ACCEL" \
  --trainer.default_root_dir "$OUT_DIR/debug" --progress.bar lines
part epoch 220 "$PY" -m jedi fit --config "$FULL_CONFIG" --trainer.accelerator "$ACCEL" --trainer.max_epochs 2 \
  --trainer.default_root_dir "$OUT_DIR/epoch" --evaluation.episodes 0 --progress.bar lines --progress.every_s 20 \
  "${EPOCH_ARGS[@]}"
for precision in 32-true bf16-mixed; do
  name="bench_$([[ $precision == 32-true ]] && echo fp32 || echo bf16)"
  part "$name" 110 "$PY" -m tools.bench.train_steps "${BENCH_ARGS[@]}" --precision "$precision" --output "$OUT_DIR/$name.json"
done
part summary 30 "$PY" -m tools.gpu.summary --out "$OUT_DIR" --full-config "$FULL_CONFIG"

for failure in "${FAILED[@]}"; do
  echo "gpu_check: error: part $failure; see $OUT_DIR" >&2
done
[[ ${#FAILED[@]} == 0 ]]
