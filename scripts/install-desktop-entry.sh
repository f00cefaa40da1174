#!/usr/bin/env bash
# Put VDR-TCA Explorer into this user's application menu: writes
# ~/.local/share/applications/vdr-tca-explorer.desktop (from resources/vdr-tca-explorer.desktop,
# with absolute paths to this checkout's venv and icon) and the icon into
# ~/.local/share/icons/hicolor/{64x64,128x128,256x256,scalable}/apps. $XDG_DATA_HOME replaces
# ~/.local/share when set, $VDR_VENV the venv as in scripts/setup.sh. Not run by the set-up.
# Usage: scripts/install-desktop-entry.sh [--uninstall]
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${VDR_VENV:-$here/.venv}"
data="${XDG_DATA_HOME:-$HOME/.local/share}"
name=vdr-tca-explorer
apps="$data/applications"
hicolor="$data/icons/hicolor"
entry="$apps/$name.desktop"
sizes=(64 128 256)

refresh_caches() {
  if command -v update-desktop-database >/dev/null 2>&1; then update-desktop-database -q "$apps" || true; fi
  if command -v gtk-update-icon-cache >/dev/null 2>&1 && [ -e "$hicolor/index.theme" ]; then
    gtk-update-icon-cache -q -t "$hicolor" || true
  fi
}

case "${1:-}" in
  "") ;;
  --uninstall)
    rm -f "$entry" "$hicolor/scalable/apps/$name.svg"
    for size in "${sizes[@]}"; do rm -f "$hicolor/${size}x${size}/apps/$name.png"; done
    refresh_caches
    echo "removed $entry and the icons"
    exit 0 ;;
  *) echo "usage: scripts/install-desktop-entry.sh [--uninstall]" >&2; exit 2 ;;
esac

exe="$venv/bin/vdrgui"
if [ ! -x "$exe" ]; then
  echo "install-desktop-entry: no $exe yet: run ./run.sh (or scripts/setup.sh) first" >&2
  exit 1
fi

# Desktop entry values: a string escapes backslashes (and newlines); an Exec argument with a
# reserved character is also quoted, with ", \`, \$ and \\ escaped inside the quotes, and % is
# doubled (Desktop Entry spec 1.4).
string_value() {
  local s="${1//\\/\\\\}"
  printf '%s' "${s//$'\n'/\\n}"
}
exec_arg() {
  local s="$1" c out="" i
  if [[ $s =~ ^[A-Za-z0-9/._+,:@=-]+$ ]]; then
    printf '%s' "$s"
    return
  fi
  for ((i = 0; i < ${#s}; i++)); do
    c="${s:i:1}"
    case "$c" in
      '"' | '`' | '$' | "\\") out+="\\$c" ;;
      %) out+="%%" ;;
      *) out+="$c" ;;
    esac
  done
  string_value "\"$out\""
}

install -d "$apps" "$hicolor/scalable/apps"
install -m 644 "$here/resources/icons/$name.svg" "$hicolor/scalable/apps/$name.svg"
for size in "${sizes[@]}"; do
  install -d "$hicolor/${size}x${size}/apps"
  install -m 644 "$here/resources/icons/$name-$size.png" "$hicolor/${size}x${size}/apps/$name.png"
done
icon="$hicolor/256x256/apps/$name.png"

tmp="$entry.tmp.$$"
while IFS= read -r line || [ -n "$line" ]; do
  case "$line" in
    Exec=*) printf 'Exec=%s\n' "$(exec_arg "$exe")" ;;
    TryExec=*) printf 'TryExec=%s\n' "$(string_value "$exe")" ;;
    Icon=*) printf 'Icon=%s\n' "$(string_value "$icon")" ;;
    *) printf '%s\n' "$line" ;;
  esac
done <"$here/resources/$name.desktop" >"$tmp"
chmod 644 "$tmp"
mv -f "$tmp" "$entry"
refresh_caches
echo "installed $entry (runs $exe)"
