#!/bin/sh
# Render the validation report of the default hand in headless Chromium
# and save a screenshot (the check that the page opens in a browser with no
# server). Needs `chromium` (Debian: apt-get install chromium).
#   sh validation/report/screenshot.sh [OUT_DIR]
set -eu
out="${1:-out/validation}"
cargo run --release --quiet -- validate --out "$out" > /dev/null
chromium --headless --no-sandbox --disable-gpu --hide-scrollbars \
  --window-size=1360,2400 --screenshot="$out/screenshot.png" \
  "file://$(cd "$out" && pwd)/index.html"
echo "wrote $out/screenshot.png"
