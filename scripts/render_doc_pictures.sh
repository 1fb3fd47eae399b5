#!/usr/bin/env bash
# Renders the pictures of docs/shaders.md from their scenes: every
# docs/pictures/NAME.toml writes docs/images/NAME.png (the scene's own
# `[output] png`, a path relative to the scene). Idempotent: a scene and its
# seed always give the same image, and PNGs are written atomically.
#
#   scripts/render_doc_pictures.sh            # every picture
#   scripts/render_doc_pictures.sh fire_ramp  # only the named ones
#
# Environment:
#   NIMBUS=path/to/nimbus  use that binary instead of `cargo build --release`
#   JOBS=N                 render N scenes at once (default 1; each render
#                          already uses every core)
#   SPP=N                  override every scene's spp (the committed pictures
#                          use the scenes' own: 480 px wide or more, 256 spp
#                          for the noise banks, which take 35 s to 4.5 min
#                          each in a release build on 2 cores, 32-128 for
#                          the rest)
set -euo pipefail
cd "$(dirname "$0")/.."

if [[ -z "${NIMBUS:-}" ]]; then
    cargo build --release --quiet
    NIMBUS=target/release/nimbus
fi
mkdir -p docs/images

if [[ $# -gt 0 ]]; then
    scenes=()
    for name in "$@"; do
        scenes+=("docs/pictures/${name%.toml}.toml")
    done
else
    scenes=(docs/pictures/*.toml)
fi

render() {
    local scene=$1 log
    log=$(mktemp)
    if "$NIMBUS" render "$scene" ${SPP:+--spp "$SPP"} >"$log" 2>&1; then
        echo "ok   $scene ($(grep -m1 -E '^ +render ' "$log" | xargs || true))"
        rm -f "$log"
    else
        echo "FAIL $scene:" >&2
        cat "$log" >&2
        rm -f "$log"
        return 1
    fi
}
export -f render
export NIMBUS SPP
printf '%s\n' "${scenes[@]}" | xargs -P "${JOBS:-1}" -I{} bash -c 'render "$@"' _ {}
du -ch docs/images/*.png | tail -1
