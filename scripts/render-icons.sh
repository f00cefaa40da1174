#!/usr/bin/env bash
# Render resources/icons/vdr-tca-explorer.svg into the PNGs beside it (64, 128 and 256 px, RGBA).
# Needs ImageMagick's convert with an SVG reader (on Debian: apt-get install imagemagick librsvg2-bin).
# Run it after editing the SVG and commit the PNGs with it.
set -euo pipefail
icons="$(cd "$(dirname "${BASH_SOURCE[0]}")/../resources/icons" && pwd)"
for size in 64 128 256; do
  convert -background none "$icons/vdr-tca-explorer.svg" -resize "${size}x${size}" \
    -strip "PNG32:$icons/vdr-tca-explorer-$size.png"
done
