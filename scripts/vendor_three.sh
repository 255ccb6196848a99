#!/usr/bin/env bash
# Fetch the vendored three.js files again from npm (three@0.147.0) and check them against the pinned hashes.
set -euo pipefail
cd "$(dirname "$0")/.."
dest=modules/quadturn/data
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
(cd "$tmp" && npm pack --silent three@0.147.0 >/dev/null && tar xzf three-0.147.0.tgz)
cp "$tmp/package/build/three.min.js" "$dest/three.min.js"
cp "$tmp/package/examples/js/controls/OrbitControls.js" "$dest/OrbitControls.js"
cp "$tmp/package/LICENSE" "$dest/three-LICENSE"
cd "$dest"
sha256sum -c <<'SUMS'
f34446bf875b5fb0dcd93819ffe1d9e182d46634ee855f5d904c6c4ac7cdbc95  three.min.js
b4c6e53f98538535b11fd6655627d47fb5877b3ad972568bff0a7026c4b6d5c4  OrbitControls.js
fbf3943930dacbf56aabb8dc5d816440bd16aa6f4cc78ddbdf12106ee1807832  three-LICENSE
SUMS
