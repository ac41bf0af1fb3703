#!/usr/bin/env bash
# Installs what is missing for wgpu_tex on Debian/Ubuntu: a Vulkan driver (Mesa lavapipe,
# the software renderer) when none is present, the window-test tools (and Chromium for
# the web page's test) when asked, and a
# virtual environment in .venv with the package (editable) and its dependencies.
# Usage: scripts/setup.sh [--with-window-tools]
set -euo pipefail
cd "$(dirname "$0")/.."

log() { printf '[setup] %s\n' "$*"; }

as_root() {
  if [ "$(id -u)" = 0 ]; then "$@"
  elif command -v sudo >/dev/null 2>&1; then sudo "$@"
  else log "need root to run: $*  (install it by hand, then rerun)"; exit 1; fi
}

APT_UPDATED=0
apt_install() {
  if ! command -v apt-get >/dev/null 2>&1; then
    log "apt-get not found: please install these yourself: $*"; exit 1
  fi
  if [ "$APT_UPDATED" = 0 ]; then
    log "apt-get update"; as_root apt-get update -qq; APT_UPDATED=1
  fi
  log "apt-get install $*"
  DEBIAN_FRONTEND=noninteractive as_root apt-get install -y -qq --no-install-recommends "$@" >/dev/null
}

have_vulkan_driver() {
  ldconfig -p 2>/dev/null | grep -q 'libvulkan\.so\.1' || return 1
  local f
  for f in /usr/share/vulkan/icd.d/*.json /etc/vulkan/icd.d/*.json; do
    [ -e "$f" ] && return 0
  done
  return 1
}

need=()
have_vulkan_driver || need+=(mesa-vulkan-drivers libvulkan1)
if [ "${1:-}" = "--with-window-tools" ]; then
  command -v Xvfb >/dev/null 2>&1 || need+=(xvfb)
  command -v xdotool >/dev/null 2>&1 || need+=(xdotool)
  # tests/test_web.py: the exported page in a real browser (Debian's chromium, driven by
  # the playwright package of the test extra; no browser download)
  command -v chromium >/dev/null 2>&1 || need+=(chromium)
  # the glfw wheel loads these X libraries
  for lib in libX11.so.6:libx11-6 libXrandr.so.2:libxrandr2 libXcursor.so.1:libxcursor1 \
             libXi.so.6:libxi6 libXinerama.so.1:libxinerama1 libXext.so.6:libxext6 \
             libXxf86vm.so.1:libxxf86vm1; do
    ldconfig -p 2>/dev/null | grep -q "${lib%%:*}" || need+=("${lib##*:}")
  done
fi
PY=${PYTHON:-python3}
command -v "$PY" >/dev/null 2>&1 || need+=(python3 python3-venv python3-pip)
if [ ${#need[@]} -gt 0 ]; then apt_install "${need[@]}"; fi

if [ ! -x .venv/bin/python ]; then
  log "creating .venv"
  if ! "$PY" -m venv .venv 2>/dev/null; then
    rm -rf .venv
    apt_install python3-venv
    "$PY" -m venv .venv
  fi
fi

stamp=.venv/.wgpu_tex-installed
want="$(cat pyproject.toml constraints.txt | sha1sum | cut -d' ' -f1)"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  log "installing the package and its dependencies into .venv"
  .venv/bin/python -m pip install -q --upgrade pip >/dev/null 2>&1 || true
  # constraints.txt: the exact versions CI tested (the package's own bounds are looser)
  .venv/bin/python -m pip install -q -c constraints.txt -e ".[test]"
  echo "$want" > "$stamp"
fi
log "ready: $(.venv/bin/python -c 'import wgpu; print("wgpu", wgpu.__version__)')"
