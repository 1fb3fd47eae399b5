#!/usr/bin/env bash
# Renders the README's shot pictures from the shipped simulation frames
# (examples/data/sim/, written by `nimbus sim`): each effect example at
# 960x540 with velocity motion blur, into docs/shots/NAME.jpg (JPEG, quality
# 92, through Pillow), with the render's summary in target/shots/NAME.log.
#
#   scripts/render_shots.sh [NAME...]     # default: fire explosion smoke ash_cloud
#
# Each render runs progressive passes for SHOT_SECONDS (default 900) seconds,
# capped at SHOT_MAX_SPP (default 1024) samples per pixel, and keeps the last
# whole pass; the log has its time, spp and estimated relative RMSE. Needs a
# release build (cargo build --release) and python3 with Pillow.
set -euo pipefail
cd "$(dirname "$0")/.."
NIMBUS=${NIMBUS:-target/release/nimbus}
SECONDS_PER_SHOT=${SHOT_SECONDS:-900}
MAX_SPP=${SHOT_MAX_SPP:-1024}
names=("$@")
[ ${#names[@]} -eq 0 ] && names=(fire explosion smoke ash_cloud)
mkdir -p target/shots docs/shots
for n in "${names[@]}"; do
  "$NIMBUS" render "examples/$n.toml" --res 960x540 --time-limit "$SECONDS_PER_SHOT" --max-spp "$MAX_SPP" \
    --plain -o "target/shots/$n.png" 2>&1 | tee "target/shots/$n.log" | grep -E "rel. RMSE  |render   |samples  "
  python3 -c "import sys; from PIL import Image; Image.open(sys.argv[1]).convert('RGB').save(sys.argv[2], quality=92)" \
    "target/shots/$n.png" "docs/shots/$n.jpg"
done
