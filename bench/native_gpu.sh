#!/usr/bin/env bash
# The benchmarks of issue 7 on a native GPU, as one command for a machine that has a GPU
# but no network (the project's lent device machines run Python 3.12 with numpy, imageio,
# matplotlib and psutil, but not wgpu).
#
#   bash bench/native_gpu.sh prepare   # here, with network: Python 3.12 wheels -> .whl/,
#                                      # Vulkan/GL loader packages -> .gl/ (both git-ignored)
#   bash bench/native_gpu.sh run       # there: carry .whl and .gl; results -> $OUT
#                                      # (or bench/native/ when OUT is unset)
#
# `run` installs the carried wheels and loaders only where they are present, so it also runs
# on an ordinary machine (lavapipe here: a rehearsal). It writes, per step, the output and
# the JSON of: the adapters wgpu sees; bench/frame_time.py --quick (ours, the floor and
# pygfx side by side on the first adapter device.py picks, a native GPU first); the cold
# start (bench/cold_start.py: 2 warm runs, 1 cold, a 40-frame rotation); the window path
# (bench/window_fps.py) when an X server can be started (Xvfb on PATH); selective shading's
# frame times and whether they follow the marked share (bench/selective.py, built-in
# scenes at 128 and 256 px). Each step has its
# own time limit; a failing step is recorded in its log and the next one runs. About 4
# minutes on lavapipe; a device call should allow 600 s.
set -u
cd "$(dirname "$0")/.."
REPO=$PWD
PY=${PYTHON:-python3}
WHEELS="wgpu==0.32.0 rendercanvas==2.7.2 cffi==2.1.1 pycparser==3.12 trimesh==5.2.4 pygfx==0.17.0
        pylinalg==0.6.8 freetype-py==2.5.1 hsluv==5.0.5 uharfbuzz==0.57.0 glfw==2.11.1"
LOADERS="libvulkan1 libegl1 libglvnd0 libopengl0 libgl1 libglx0 libgles2"

prepare() {
    mkdir -p .whl .gl /tmp/amd64/partial
    # shellcheck disable=SC2086
    "$PY" -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 \
        --implementation cp --platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 \
        --platform manylinux_2_17_x86_64 --platform manylinux2014_x86_64 \
        --platform manylinux_2_12_x86_64 --platform manylinux1_x86_64 -d .whl $WHEELS || exit 1
    o='-oAPT::Architecture=amd64 -oAPT::Architectures=amd64 -oDir::State::Lists=/tmp/amd64'
    # shellcheck disable=SC2086
    apt-get $o update -qq && (cd .gl && apt-get $o download $LOADERS) || exit 1
    du -sh .whl .gl
}

step() {   # step NAME LIMIT_S COMMAND...: run one step, log it, never stop the script
    local name=$1 limit=$2
    shift 2
    echo "== $name (limit ${limit}s)"
    timeout "$limit" "$@" >"$OUT/$name.log" 2>&1
    local rc=$?
    echo "   exit $rc; $(grep -v -i warn "$OUT/$name.log" | tail -n 4 | tr '\n' ' ' | cut -c1-600)"
}

run() {
    OUT=${OUT:-$REPO/bench/native}
    mkdir -p "$OUT"
    if compgen -G ".gl/*.deb" >/dev/null; then
        for f in .gl/*.deb; do dpkg -x "$f" /; done
        ldconfig
    fi
    if compgen -G ".whl/*.whl" >/dev/null; then
        "$PY" -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade \
            --target /tmp/site .whl/*.whl || exit 1
        export PYTHONPATH=/tmp/site:$REPO
    else
        export PYTHONPATH=$REPO
    fi
    local nv=/usr/local/nvidia/share
    if [ -f $nv/vulkan/icd.d/nvidia_icd.json ]; then
        export VK_DRIVER_FILES=$nv/vulkan/icd.d/nvidia_icd.json
        export __EGL_VENDOR_LIBRARY_FILENAMES=$nv/glvnd/egl_vendor.d/10_nvidia.json
    fi
    export PYTHONUNBUFFERED=1 XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-$(mktemp -d)}
    command -v nvidia-smi >/dev/null && nvidia-smi -L >"$OUT/nvidia-smi.txt" 2>&1
    step adapters 60 "$PY" -c "import wgpu; [print(a.summary) for a in wgpu.gpu.enumerate_adapters_sync()]"
    step info 60 "$PY" -m wgpu_tex info
    step frame_time 300 "$PY" bench/frame_time.py --quick --json "$OUT/frame_time.json" \
        --plot "$OUT/frame_time.png" --markdown "$OUT/frame_time.md"
    step cold_start 240 "$PY" bench/cold_start.py --runs 2 --cold-runs 1 --rotation-frames 40 \
        --json "$OUT/cold_start.json"
    # issue 31: selective shading's frame time against the default and uniform
    # supersampling, where the GPU's stencil can reject the unmarked pixels early
    step selective 150 "$PY" bench/selective.py --sizes 128,256 --views 1 \
        --cases carve,mirror,torus,uv --out "$OUT/selective_timing.json"
    step selective_extremes 90 "$PY" bench/selective.py --extremes --sizes 128,256 \
        --cases carve,mirror,torus,uv --extremes-out "$OUT/selective_extremes.json"
    if command -v Xvfb >/dev/null; then
        Xvfb :77 -screen 0 800x600x24 -nolisten tcp >/dev/null 2>&1 &
        local xvfb=$!
        sleep 2
        DISPLAY=:77 step window_fps 90 "$PY" bench/window_fps.py --seconds 3 --json "$OUT/window_fps.json"
        kill $xvfb 2>/dev/null
    else
        echo "no X server (Xvfb) here: the window path was not measured" | tee "$OUT/window_fps.log"
    fi
    ls -la "$OUT"
}

case "${1:-}" in
    prepare) prepare ;;
    run) run ;;
    *) sed -n '2,18p' "$0"; exit 2 ;;
esac
