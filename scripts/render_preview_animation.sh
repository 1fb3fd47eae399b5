#!/usr/bin/env bash
# Renders the README's animated preview: 24 frames (17-40) of a fire
# simulated at 64 cells across (`nimbus sim fire --res 64`, about half a
# minute), each rendered at 320x180 through examples/fire.toml with its
# motion blur, assembled into docs/shots/fire_preview.gif (Pillow, 12 fps
# rather than 24, so a reader can follow the flames).
#
#   scripts/render_preview_animation.sh
#
# Needs a release build and python3 with Pillow.
set -euo pipefail
cd "$(dirname "$0")/.."
NIMBUS=${NIMBUS:-target/release/nimbus}
SPP=${PREVIEW_SPP:-24}
work=target/preview
mkdir -p "$work" docs/shots
"$NIMBUS" sim fire --res 64 --frames 17-40 -o "$work/fire.\$F4.vdb"
"$NIMBUS" render examples/fire.toml --frames 17-40 --res 320x180 --spp "$SPP" --plain -q \
  --set "volumes.0.file=\"$PWD/$work/fire.\$F4.vdb\"" --set "output.exr=\"$PWD/$work/fire.\$F4.exr\"" \
  -o "$PWD/$work/fire.\$F4.png"
python3 - "$work" <<'PY'
import glob, sys
from PIL import Image
frames = [Image.open(p).convert("RGB") for p in sorted(glob.glob(sys.argv[1] + "/fire.*.png"))]
pal = [f.quantize(colors=128, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE) for f in frames]
pal[0].save("docs/shots/fire_preview.gif", save_all=True, append_images=pal[1:], duration=83, loop=0, optimize=True)
print(f"docs/shots/fire_preview.gif: {len(frames)} frames")
PY
