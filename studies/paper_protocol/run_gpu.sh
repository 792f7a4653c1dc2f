#!/bin/sh
# The paper's whole localization protocol in one call on a GPU machine: the paper layout's map and its
# features made there, then every model of random TP 3 x 10, holes 3 x 10, spacing 2 cm 2 x 30 and
# 5 ... 200 cm 3 x 30 (paper-cnn, random-input, inv-cnn, centroid, knn), one protocol.npz back.
#
#   studies/paper_protocol/run_gpu.sh [RESULTS_DIR]      # default $OUT (the device runner's folder) or out/
#
# Environment: SUBFRAMES (24: subframes a stop of the map; the published map has 366), PRECISION (fp32, as
# the paper; tf32 or bf16 to go faster), WORK (scratch for the map, features and per-task results,
# default /tmp/paper-protocol; resumable: rerun to finish an interrupted run), PY (python).
#
# Estimate of its wall time at SUBFRAMES=24 (11.9 rows a location, 47,846 rows), from measured rates
# where there are any (python -m studies.paper_protocol.estimate prints it):
#   generate  ~2.3 min: measured 2 min 20 s on this project's 2-core machine (README "Paper scale"); one
#             process a map, so 16 cores do not shorten it
#   preprocess ~0.3 min: measured 42.6 s for the 366-subframe map (15x the rows) on 2 cores
#   training  ~5 min, NOT measured (no GPU has run it yet): 4.3e8 training samples and 8.7e8 validation
#             rows (epochs as bench_ensemble assumes: 30 CNN, 17 random-input), at an assumed 0.4 us a
#             training sample and 0.13 us a validation row (12.2 and 4.1 MFLOP at ~30 TFLOP/s sustained
#             fp32 in groups of 30 members); on this CPU the same is 198 and 57 us (bench_ensemble)
#   in all    ~8 min; write the measured times (printed at the end, and in RESULTS_DIR/wall.txt) into the
#             README's "Paper scale" when it has run.
set -eu
cd "$(dirname "$0")/../.."
RESULTS=${1:-${OUT:-out/paper-protocol}}
WORK=${WORK:-/tmp/paper-protocol}
SUBFRAMES=${SUBFRAMES:-24}
PRECISION=${PRECISION:-fp32}
PY=${PY:-python}
export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}"
mkdir -p "$RESULTS" "$WORK"
"$PY" -c "import torch, h5py, scipy, numpy; assert torch.cuda.is_available(), 'no CUDA device visible'; print('torch', torch.__version__, torch.cuda.get_device_name(0))"
t0=$(date +%s)
[ -f "$WORK/features.h5" ] || {
  "$PY" -m opencsi generate --config assets/configs/paper.toml --subframes "$SUBFRAMES" --workers 1 \
    --out "$WORK/map.h5"
  t1=$(date +%s)
  "$PY" -m opencsi preprocess "$WORK/map.h5" --out "$WORK/features.h5"
  rm -f "$WORK/map.h5"  # the store is what the features came from; only the features train
  echo "generate_s $((t1 - t0))" > "$WORK/wall.txt"
}
t2=$(date +%s)
echo "features_s $((t2 - t0))" >> "$WORK/wall.txt"
"$PY" -m opencsi protocol --features "$WORK/features.h5" --out "$WORK/run" --device cuda \
  --precision "$PRECISION" --workers 1 --reduction "map of $SUBFRAMES subframes a stop (the paper's 366)"
t3=$(date +%s)
echo "protocol_s $((t3 - t2))" >> "$WORK/wall.txt"
cp "$WORK/run/protocol.npz" "$RESULTS/protocol.npz"
cp "$WORK/wall.txt" "$RESULTS/wall.txt"
cat "$RESULTS/wall.txt"
