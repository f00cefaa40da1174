#!/usr/bin/env bash
# Set up everything VDR-TCA Explorer needs on a Debian/Ubuntu machine with Python >= 3.11:
# the system libraries Qt needs (installed with apt-get when missing), a virtual environment in
# .venv (or $VDR_VENV) and the package with its dependencies from pyproject.toml.
# Usage: scripts/setup.sh [--test] [--extras LIST]
#   --test           also installs the test tools, Xvfb, xdotool and the SVG renderers
#   --extras LIST    also installs the package's optional extras, comma-separated (dask: sweeps on
#                    Dask; cluster: vdr-tca cluster); the same from $VDR_EXTRAS, so that
#                    VDR_EXTRAS=dask ./run.sh sets up with Dask and launches the app
#
# A second run on a complete machine does nothing and takes a few tens of milliseconds: the
# package is installed editable (source edits need no reinstall) and pip runs again only when
# $venv/.vdr-setup-stamp does not match (pyproject.toml and engine/__init__.py, this checkout's path, the venv's Python,
# the extras asked for) or a file the last install left in the venv is gone. Delete the stamp to
# force a reinstall.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="${VDR_VENV:-$here/.venv}"
python="${PYTHON:-python3}"
stamp="$venv/.vdr-setup-stamp"

usage="usage: scripts/setup.sh [--test] [--extras LIST]"
test_tools=0
extras_asked="${VDR_EXTRAS:-}"
while (($#)); do
  case "$1" in
    --test) test_tools=1 ;;
    --extras)
      (($# >= 2)) || { echo "$usage" >&2; exit 2; }
      extras_asked="${extras_asked:+$extras_asked,}$2"; shift ;;
    --extras=*) extras_asked="${extras_asked:+$extras_asked,}${1#--extras=}" ;;
    *) echo "$usage" >&2; exit 2 ;;
  esac
  shift
done
# The extras pyproject.toml names (an unknown one is refused here, not by pip after a minute).
known_extras=" $(sed -n '/^\[project.optional-dependencies\]/,/^\[/s/^\([a-z][a-z0-9_-]*\) *= *\[.*/\1/p' \
  "$here/pyproject.toml" | tr '\n' ' ')"
asked_extras=()
IFS=, read -r -a split_extras <<<"$extras_asked"
for extra in "${split_extras[@]}"; do
  extra="${extra// /}"
  if [ -z "$extra" ]; then continue; fi
  if [[ "$known_extras" != *" $extra "* ]]; then
    echo "setup: unknown extra '$extra'; the package has:$known_extras" >&2
    exit 2
  fi
  asked_extras+=("$extra")
done

# --- System packages --------------------------------------------------------------------------
# Shared libraries the Qt wheels load (core, widgets, the xcb and offscreen platforms), and the
# Debian packages that provide them.
declare -A libs=(
  [libEGL.so.1]=libegl1 [libGL.so.1]=libgl1 [libxkbcommon.so.0]=libxkbcommon0
  [libfontconfig.so.1]=libfontconfig1 [libglib-2.0.so.0]=libglib2.0-0 [libdbus-1.so.3]=libdbus-1-3
  [libxkbcommon-x11.so.0]=libxkbcommon-x11-0 [libxcb-cursor.so.0]=libxcb-cursor0
  [libxcb-icccm.so.4]=libxcb-icccm4 [libxcb-keysyms.so.1]=libxcb-keysyms1
  [libxcb-image.so.0]=libxcb-image0 [libxcb-randr.so.0]=libxcb-randr0
  [libxcb-render-util.so.0]=libxcb-render-util0 [libxcb-shape.so.0]=libxcb-shape0
  [libxcb-xkb.so.1]=libxcb-xkb1 [libX11-xcb.so.1]=libx11-xcb1
  [libxcb.so.1]=libxcb1 [libxcb-render.so.0]=libxcb-render0 [libxcb-shm.so.0]=libxcb-shm0
  [libxcb-sync.so.1]=libxcb-sync1 [libxcb-xfixes.so.0]=libxcb-xfixes0 [libxcb-util.so.1]=libxcb-util1
)
# Programs the test set-up needs (only with --test), and their Debian packages. Xvfb: the
# tests start it themselves (no xvfb-run, so no xauth); xdotool: they move the mouse and turn its
# wheel; rsvg-convert (librsvg) and a headless Chromium draw the exported SVGs in
# tests/vdrgui_tests/test_svg_export.py.
declare -A test_programs=([Xvfb]=xvfb [xdotool]=xdotool [rsvg-convert]=librsvg2-bin [chromium]=chromium)

# The names in the dynamic linker's cache, read once (a `ldconfig -p | grep -q` pipeline fails
# under pipefail whenever grep exits first and ldconfig gets SIGPIPE: a false "missing").
declare -A cached=()
read_linker_cache() {
  cached=()
  local ldconfig out name _
  ldconfig="$(command -v ldconfig || true)"
  local candidate
  for candidate in /sbin/ldconfig /usr/sbin/ldconfig; do   # not on a user's PATH on Debian
    if [ -z "$ldconfig" ] && [ -x "$candidate" ]; then ldconfig="$candidate"; fi
  done
  if [ -z "$ldconfig" ]; then return 0; fi
  out="$("$ldconfig" -p 2>/dev/null)" || out=""
  while read -r name _; do
    if [ -n "$name" ]; then cached[$name]=1; fi
  done <<<"$out"
}
# A library is there if the linker's cache names it; without a cache (no ldconfig, or it prints
# nothing) look for the file in the usual library directories instead.
have_lib() {
  if ((${#cached[@]})); then
    [ -n "${cached[$1]:-}" ]
    return
  fi
  local dir
  for dir in /lib /lib64 /usr/lib /usr/lib64 /usr/local/lib /lib/*-linux-gnu* /usr/lib/*-linux-gnu*; do
    if [ -e "$dir/$1" ]; then return 0; fi
  done
  return 1
}
missing_packages() {
  missing=()
  read_linker_cache
  local lib prog
  for lib in "${!libs[@]}"; do
    have_lib "$lib" || missing+=("${libs[$lib]}")
  done
  if ((test_tools)); then
    for prog in "${!test_programs[@]}"; do
      command -v "$prog" >/dev/null 2>&1 || missing+=("${test_programs[$prog]}")
    done
  fi
}

missing_packages
if ((${#missing[@]})); then
  mapfile -t missing < <(printf '%s\n' "${missing[@]}" | sort -u)
  if ! command -v apt-get >/dev/null 2>&1; then
    echo "setup: warning: no apt-get here; install these (Debian names) yourself: ${missing[*]}" >&2
  else
    echo "setup: installing system packages: ${missing[*]} (apt-get; usually 10 s to a few minutes)" >&2
    sudo=()
    if [ "$(id -u)" -ne 0 ]; then
      command -v sudo >/dev/null 2>&1 || {
        echo "setup: not root and no sudo: run  apt-get install ${missing[*]}  as root" >&2; exit 1; }
      sudo=(sudo)
    fi
    started=$SECONDS
    "${sudo[@]}" apt-get update -qq
    "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive \
      apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
    echo "setup: system packages done in $((SECONDS - started)) s" >&2
    missing_packages
    if ((${#missing[@]})); then
      echo "setup: warning: still missing after apt-get install: ${missing[*]}" >&2
    fi
  fi
fi

# --- Virtual environment and the package ------------------------------------------------------
# A venv whose Python no longer runs (its base interpreter removed or upgraded) is made anew.
if ! pyver="$("$venv/bin/python" -I -S -c 'import sys; print(sys.version.replace("\n", " "))' 2>/dev/null)"; then
  clear=()
  if [ -e "$venv/pyvenv.cfg" ]; then
    echo "setup: $venv/bin/python does not run: making the venv anew" >&2
    clear=(--clear)
  fi
  rm -f "$stamp"
  echo "setup: making the virtual environment $venv" >&2
  "$python" -m venv "${clear[@]}" "$venv"
  pyver="$("$venv/bin/python" -I -S -c 'import sys; print(sys.version.replace("\n", " "))')"
fi

# engine/__init__.py holds the version that pyproject.toml reads (the installed metadata has it).
key="$({ cat "$here/pyproject.toml" "$here/engine/__init__.py"; printf '\n%s\n%s\n' "$here" "$pyver"; } | sha256sum)"
key="${key%% *}"
want_extras=("${asked_extras[@]}")
if ((test_tools)); then want_extras+=(test); fi

# Is the stamp current? Its format: "key HASH", "extras NAME...", then "file PATH" for every
# file or directory the install left that must still be there.
reason=""
had_extras=()
if [ ! -e "$stamp" ]; then
  reason="first install"
else
  stamp_key=""
  while read -r kind value; do
    case "$kind" in
      key) stamp_key="$value" ;;
      extras) read -r -a had_extras <<<"$value" ;;
      file) if [ -z "$reason" ] && [ ! -e "$value" ]; then reason="$value is gone"; fi ;;
    esac
  done <"$stamp"
  if [ "$stamp_key" != "$key" ]; then
    reason="pyproject.toml, the checkout's path or the venv's Python changed"
  fi
  for extra in "${want_extras[@]}"; do
    if [ -z "$reason" ] && [[ " ${had_extras[*]} " != *" $extra "* ]]; then
      reason="the [$extra] extra is not installed yet"
    fi
  done
fi

if [ -n "$reason" ]; then
  # Keep the extras installed before, so that ./run.sh after ./test.sh does not drop the test tools
  # from the stamp (and the next ./test.sh does not reinstall).
  mapfile -t extras < <(printf '%s\n' "${had_extras[@]}" "${want_extras[@]}" | sed '/^$/d' | sort -u)
  spec="$here"
  if ((${#extras[@]})); then
    spec="${here}[$(IFS=,; echo "${extras[*]}")]"
  fi
  # What is installed, read from pyproject.toml's dependencies (the names before any version).
  deps="$(sed -n '/^dependencies = \[/,/^\]/p' "$here/pyproject.toml" | grep -o '^ *"[A-Za-z0-9_.-]*' | tr -d ' "' | paste -sd, - | sed 's/,/, /g')" || deps=""
  deps="${deps:-the dependencies of pyproject.toml}"
  if ((${#extras[@]})); then deps="$deps and the extras ${extras[*]}"; fi
  echo "setup: installing the package into $venv ($reason): $deps" >&2
  echo "setup: pip downloads and installs them: usually 30 s to 2 min the first time (a few seconds after a change)" >&2
  started=$SECONDS
  rm -f "$stamp"   # an interrupted install must not look finished
  "$venv/bin/python" -m pip --version >/dev/null 2>&1 || "$venv/bin/python" -m ensurepip -q
  if ! out="$("$venv/bin/python" -m pip install -q --disable-pip-version-check -e "$spec" 2>&1)"; then
    printf '%s\n' "$out" >&2
    echo "setup: pip install failed" >&2
    exit 1
  fi
  printf '%s\n' "$out" | grep -v -e "^WARNING: Location" -e "^$" >&2 || true
  echo "setup: installed in $((SECONDS - started)) s; checking that engine, numba and numpy import" >&2
  "$venv/bin/python" -c "import engine, numba, numpy" # fail here, not later, if the install is broken

  tmp="$stamp.tmp.$$"
  {
    echo "# written by scripts/setup.sh after a successful install; delete it to force a reinstall"
    echo "key $key"
    echo "extras ${extras[*]}"
    for f in "$venv"/bin/* "$venv"/lib/python*/site-packages/*.dist-info "$venv"/lib/python*/site-packages/*.pth; do
      if [ -e "$f" ]; then echo "file $f"; fi
    done
  } >"$tmp"
  mv -f "$tmp" "$stamp"
  echo "setup: done in $((SECONDS - started)) s (later runs check the stamp and say nothing)" >&2
fi
