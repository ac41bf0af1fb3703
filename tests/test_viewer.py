"""The viewer (key map, trackball, zoom and speed steps; the window under Xvfb driven by
xdotool) and turntables."""
from __future__ import annotations

import json
import os
import queue
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from wgpu_tex.apps import window
from wgpu_tex.scene.camera import rotation_matrix
from wgpu_tex.apps.viewer_state import (SPEED_STEP, WHEEL_STEP, WRAP_CYCLE, ZOOM_STEP, ViewerState,
                                   arcball_point, axis_angle_matrix, euler_xyz_degrees, key_help)

REPO = Path(__file__).resolve().parents[1]


# -- the state machine -------------------------------------------------------------------
@pytest.mark.parametrize("key, technique", [("1", "mirror"), ("e", "mirror"), ("2", "carve"),
                                            ("t", "carve"), ("3", "torus"), ("d", "torus"),
                                            ("E", "mirror"), ("D", "torus")])
def test_technique_keys(key, technique):
    st = ViewerState(technique="carve" if technique != "carve" else "torus")
    assert st.handle_key(key) == "technique"
    assert st.technique == technique


def test_zoom_keys_and_wheel_step_geometrically():
    st = ViewerState(zoom=2.0)
    assert st.handle_key("+") == "zoom" and st.zoom == pytest.approx(2.0 * ZOOM_STEP)
    assert st.handle_key("=", ("Shift",)) == "zoom"      # glfw reports '+' as Shift+'='
    assert st.zoom == pytest.approx(2.0 * ZOOM_STEP ** 2)
    st.handle_key("-")
    st.handle_key("-")
    assert st.zoom == pytest.approx(2.0)
    st.wheel(-100.0)   # one notch up: closer
    assert st.zoom == pytest.approx(2.0 * WHEEL_STEP)
    st.wheel(300.0)    # three notches down
    assert st.zoom == pytest.approx(2.0 / WHEEL_STEP ** 2)
    for _ in range(200):
        st.handle_key("-")
    assert st.zoom == pytest.approx(0.05)   # clamped, never zero


def test_speed_steps_are_30_percent():
    assert SPEED_STEP == 1.3
    st = ViewerState(speed=40.0)
    st.handle_key("f")
    assert st.speed == pytest.approx(52.0)
    st.handle_key("f")
    assert st.speed == pytest.approx(67.6)
    st.handle_key("s")
    st.handle_key("s")
    st.handle_key("s")
    assert st.speed == pytest.approx(40.0 / 1.3)


def test_stationary_by_default_and_space_toggles_running():
    st = ViewerState()
    R0 = st.rotation.copy()
    assert not st.running
    assert st.advance(0.5) is False
    np.testing.assert_array_equal(st.rotation, R0)
    assert st.handle_key(" ") == "running" and st.running
    st.speed = 90.0
    assert st.advance(1.0) is True
    # a quarter turn about y: the point in front (+z) goes to the right (+x)
    np.testing.assert_allclose(st.rotation @ [0, 0, 1], [1, 0, 0], atol=1e-12)
    st.handle_key(" ")
    assert not st.running


def test_toggles_and_wrap_cycle():
    st = ViewerState(technique="torus", wrap={"torus": "repeat"}, filter={"torus": "linear"})
    seen = []
    for _ in range(len(WRAP_CYCLE)):
        assert st.handle_key("w") == "wrap"
        seen.append(st.wrap["torus"])
    assert seen == ["mirror", "border", "clamp", "repeat"]
    assert st.handle_key("n") == "filter" and st.filter["torus"] == "nearest"
    st.handle_key("n")
    assert st.filter["torus"] == "linear"
    assert st.handle_key("l") == "lookup" and st.lookup == "normal"
    assert st.handle_key("i") == "light" and st.light is False
    assert st.handle_key("p") == "projection" and st.projection == "ortho"
    st.handle_key("p")
    assert st.projection == "perspective"


def test_window_requests_and_unknown_keys():
    st = ViewerState()
    assert st.handle_key("Escape") == "quit"
    assert st.handle_key("q") == "quit"
    assert st.handle_key("F12") == "screenshot"
    assert st.handle_key("?") == "help"
    assert st.handle_key("/", ("Shift",)) == "help"      # glfw's '?'
    assert st.handle_key("h") == "help"
    before = (st.technique, st.zoom, st.speed, st.running, st.lookup, st.light, st.projection)
    for k in ("x", "ArrowUp", "Shift", "9", "!"):
        assert st.handle_key(k) is None
    assert (st.technique, st.zoom, st.speed, st.running, st.lookup, st.light, st.projection) == before
    text = key_help()
    for k in ("1 / e", "2 / t", "3 / d", "space", "f / s", "F12", "? / h"):
        assert k in text


def test_reset_restores_initial_view():
    R = rotation_matrix(10, 20, 30)
    st = ViewerState(rotation=R, zoom=1.5)
    st.begin_drag(10, 10, (100, 100))
    st.drag_to(90, 40)
    st.handle_key("+")
    assert st.handle_key("r") == "reset"
    np.testing.assert_allclose(st.rotation, R)
    assert st.zoom == 1.5


# -- rotation maths ----------------------------------------------------------------------------
def test_euler_round_trip_including_gimbal_lock():
    rng = np.random.default_rng(3)
    cases = [tuple(a) for a in rng.uniform(-180, 180, size=(200, 3))]
    cases += [(30, 90, 0), (-45, -90, 0), (0, 90, 60), (10, -90, -20), (0, 0, 0), (180, 0, 0)]
    for angles in cases:
        R = rotation_matrix(*angles)
        back = rotation_matrix(*euler_xyz_degrees(R))
        np.testing.assert_allclose(back, R, atol=1e-9, err_msg=str(angles))


def test_axis_angle_matches_camera_rotations():
    np.testing.assert_allclose(axis_angle_matrix((0, 1, 0), 35), rotation_matrix(0, 35, 0), atol=1e-12)
    np.testing.assert_allclose(axis_angle_matrix((1, 0, 0), -70), rotation_matrix(-70, 0, 0), atol=1e-12)


def test_trackball_drag_right_turns_the_front_to_the_right():
    st = ViewerState()
    size = (400, 300)          # ball radius: 150 px
    st.begin_drag(200, 150, size)
    st.drag_to(200 + 75, 150)  # half the ball radius to the right
    # the ball point under the pointer follows it: (0,0,1) -> (0.5, 0, sqrt(0.75))
    np.testing.assert_allclose(st.rotation @ [0, 0, 1], [0.5, 0, np.sqrt(0.75)], atol=1e-12)
    np.testing.assert_allclose(st.rotation @ [0, 1, 0], [0, 1, 0], atol=1e-12)  # about y
    st.end_drag()
    assert st.drag is None and st.drag_to(0, 0) is False


def test_trackball_drag_down_turns_the_front_down_and_composes():
    st = ViewerState(rotation=rotation_matrix(0, 40, 0))
    st.begin_drag(100, 100, (200, 200))
    st.end_drag(100, 100 + 50)           # screen y grows downward
    # the front point follows the pointer down: (0,0,1) -> (0, -0.5, cos 30), i.e. +30 deg about x
    expected = rotation_matrix(30, 0, 0) @ rotation_matrix(0, 40, 0)
    np.testing.assert_allclose(st.rotation, expected, atol=1e-12)


def test_arcball_point_is_continuous_at_the_rim():
    inside = arcball_point(100 + 70.71, 100, 200, 200)
    outside = arcball_point(100 + 70.72, 100, 200, 200)
    assert np.linalg.norm(inside - outside) < 1e-3
    far = arcball_point(1e4, 100, 200, 200)
    assert abs(np.linalg.norm(far) - 1) < 1e-12 and far[0] > 0.99


def test_apply_writes_state_into_scene_and_own_texture():
    from wgpu_tex.api import make_object, make_scene
    from wgpu_tex.apps.window import _own_texture
    from wgpu_tex.techniques import default_texture
    obj = _own_texture(make_object("mirror"))
    scene = make_scene([], size=64)
    st = ViewerState(technique="mirror", rotation=rotation_matrix(0, 30, 0), zoom=2.0)
    st.handle_key("w")            # clamp -> repeat
    st.handle_key("n")
    st.handle_key("l")
    st.handle_key("i")
    st.apply(scene, obj)
    assert scene.objects == [obj] and scene.zoom == 2.0 and scene.light.enabled is False
    np.testing.assert_allclose(obj.rotation, (0, 30, 0), atol=1e-9)
    assert obj.params["lookup"] == "normal"
    assert (obj.texture.wrap, obj.texture.filter) == ("repeat", "nearest")
    shared = default_texture("hills")
    assert (shared.wrap, shared.filter) == ("clamp", "linear")   # the default is untouched


# -- turntable ------------------------------------------------------------------------------------
def test_turntable_rotations_turn_about_y_after_the_base():
    from wgpu_tex.apps.turntable import turntable_rotations
    rots = turntable_rotations((20, 0, 10), 4)
    base = rotation_matrix(20, 0, 10)
    for i, angles in enumerate(rots):
        np.testing.assert_allclose(rotation_matrix(*angles), rotation_matrix(0, 90 * i, 0) @ base,
                                   atol=1e-9)


def test_turntable_output_checks(monkeypatch, tmp_path):
    from wgpu_tex.errors import BadInputError
    from wgpu_tex.apps.turntable import check_output
    assert check_output(tmp_path / "a.GIF", 2.0) == "gif"
    with pytest.raises(BadInputError, match="gif or .mp4"):
        check_output(tmp_path / "a.avi", 2.0)
    with pytest.raises(BadInputError, match="positive"):
        check_output(tmp_path / "a.gif", 0.0)
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)   # as if not installed
    with pytest.raises(BadInputError, match="pip install imageio-ffmpeg"):
        check_output(tmp_path / "a.mp4", 2.0)


@pytest.mark.gpu
def test_turntable_gif_has_distinct_frames_and_reuses_pipelines(renderer, tmp_path):
    import imageio.v3 as iio
    from wgpu_tex.api import make_object, make_scene
    from wgpu_tex.apps.turntable import render_turntable, write_animation
    obj = make_object("torus", rotate=(60, 0, 0))
    scene = make_scene([obj], size=64, msaa=1)
    renderer.render(scene)                 # warm: pipelines, geometry, texture
    before = dict(renderer.counters)
    images = render_turntable(scene, renderer, 4, progress=False)
    after = renderer.counters
    assert after["pipelines_created"] == before.get("pipelines_created", 0)
    assert after["compute_passes"] == before.get("compute_passes", 0)
    assert after["texture_uploads"] == before.get("texture_uploads", 0)
    assert after["uniform_writes"] - before.get("uniform_writes", 0) >= 3   # the rotation
    assert obj.rotation == (60, 0, 0)      # restored
    # frame 0 is the unturned object
    np.testing.assert_array_equal(images[0], renderer.render(scene)[..., :3])
    out = tmp_path / "t.gif"
    write_animation(out, images, seconds=1.0)
    frames = iio.imread(out, index=None)
    assert frames.shape[:3] == (4, 64, 64)
    for i in range(4):
        for j in range(i + 1, 4):
            diff = np.abs(frames[i].astype(int) - frames[j].astype(int)).max(axis=-1)
            assert (diff > 40).mean() > 0.02, f"frames {i} and {j} barely differ"
    assert iio.immeta(out)["duration"] == 250


@pytest.mark.gpu
def test_turntable_command_writes_gif(tmp_path):
    import imageio.v3 as iio
    out = tmp_path / "carve.gif"
    res = subprocess.run([sys.executable, "-m", "wgpu_tex", "turntable", "carve", "-o", str(out),
                          "--frames", "4", "--size", "64", "--msaa", "1", "--quiet"],
                         cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)},
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    frames = iio.imread(out, index=None)
    assert frames.shape[:3] == (4, 64, 64)
    assert all(np.abs(frames[i].astype(int) - frames[i + 1]).max() > 40 for i in range(3))
    assert "glfw" not in res.stderr


def test_headless_commands_do_not_import_window_libraries():
    code = ("import sys; from wgpu_tex.apps import cli, turntable, window, viewer_state; cli.build_parser();"
            "bad = [m for m in sys.modules if m.split('.')[0] in ('glfw', 'PySide6', 'PyQt6') "
            "or m.startswith('rendercanvas.glfw') or m.startswith('rendercanvas.qt')]; print(bad)")
    res = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(REPO)}, timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"


def test_course_inputs_report_each_fallback(tmp_path):
    from wgpu_tex.apps.window import course_inputs
    (tmp_path / "envmap.ppm").write_bytes(b"P6\n1 1\n255\n\x00\x00\x00")
    lines = []
    found = course_inputs(tmp_path, out=lines.append)
    assert found["envmap.ppm"] == str(tmp_path / "envmap.ppm")
    assert found["input.t"] is None and found["tilable.ppm"] is None
    assert found["marble.rgb"] is None
    missing = [ln for ln in lines if "not found" in ln]
    assert len(missing) == 3
    assert any("input.t" in ln and "built-in model (knot)" in ln for ln in missing)
    assert any("marble.rgb" in ln and "marble" in ln for ln in missing)
    assert any("tilable.ppm" in ln and "brick" in ln for ln in missing)


# -- the window under Xvfb, driven by xdotool ---------------------------------------------------------
WAIT = 120.0   # seconds: an upper bound for any one wait (lavapipe compiles pipelines slowly)


def _need_tools():
    missing = [b for b in ("Xvfb", "xdotool") if shutil.which(b) is None]
    if missing:
        msg = f"window test needs {' and '.join(missing)} (apt-get install xvfb xdotool)"
        if os.environ.get("CI"):
            pytest.fail("CI: " + msg)
        pytest.skip(msg)


def _free_display() -> int:
    for n in range(91, 400):
        if not (Path(f"/tmp/.X{n}-lock").exists() or Path(f"/tmp/.X11-unix/X{n}").exists()):
            return n
    raise RuntimeError("no free X display number")


@pytest.fixture
def xvfb():
    _need_tools()
    n = _free_display()
    proc = subprocess.Popen(["Xvfb", f":{n}", "-screen", "0", "800x600x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    sock = Path(f"/tmp/.X11-unix/X{n}")
    deadline = time.monotonic() + 30
    while not sock.exists():
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"Xvfb :{n} did not start")
        time.sleep(0.05)
    yield f":{n}"
    proc.terminate()
    try:
        proc.wait(timeout=10)
    except subprocess.TimeoutExpired:
        proc.kill()


class ViewerProcess:
    """``wgpu-tex view`` in a subprocess on an X display: keys, pointer, screenshots."""

    def __init__(self, display, shots: Path, args):
        self.env = {k: v for k, v in os.environ.items() if k != "WAYLAND_DISPLAY"}
        self.env.update(DISPLAY=display, PYTHONPATH=str(REPO), WGPU_TEX_SCREENSHOT_DIR=str(shots))
        self.shots = shots
        self.count = 0
        self.lines: queue.Queue = queue.Queue()
        self.log: list[str] = []
        self.proc = subprocess.Popen([sys.executable, "-m", "wgpu_tex", *args], cwd=REPO,
                                     env=self.env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     text=True)
        threading.Thread(target=self._read, daemon=True).start()
        self.wid = self.xdo("search", "--sync", "--name", "^wgpu-tex").split()[0]
        self.xdo("windowfocus", "--sync", self.wid)

    def _read(self):
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))

    def xdo(self, *args) -> str:
        res = subprocess.run(["xdotool", *args], env=self.env, capture_output=True, text=True,
                             timeout=WAIT)
        assert res.returncode == 0, f"xdotool {' '.join(args)}: {res.stderr}"
        return res.stdout

    def wait_line(self, prefix: str) -> str:
        deadline = time.monotonic() + WAIT
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=0.2)
            except queue.Empty:
                assert self.proc.poll() is None, f"viewer exited ({self.proc.returncode}): {self.log}"
                continue
            self.log.append(line)
            if line.startswith(prefix):
                return line
        pytest.fail(f"no '{prefix}' line from the viewer within {WAIT} s; got {self.log}")

    def key(self, *keys):
        self.xdo("key", "--delay", "30", *keys)

    def shot(self) -> np.ndarray:
        import imageio.v3 as iio
        self.key("F12")
        self.count += 1
        line = self.wait_line("screenshot:")
        path = self.shots / f"wgpu-tex-{self.count:04d}.png"
        assert str(path) in line, line
        return iio.imread(path)[..., :3]

    def drag(self, x0, y0, x1, y1, steps=6):
        self.xdo("mousemove", "--window", self.wid, str(x0), str(y0))
        self.xdo("mousedown", "1")
        for i in range(1, steps + 1):
            self.xdo("mousemove", "--window", self.wid, str(round(x0 + (x1 - x0) * i / steps)),
                     str(round(y0 + (y1 - y0) * i / steps)))
        self.xdo("mouseup", "1")

    def close(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=30)


def _offscreen(renderer, technique, size, **kw):
    from wgpu_tex.api import make_object, make_scene
    scene_kw = {k: kw.pop(k) for k in ("zoom",) if k in kw}
    return renderer.render(make_scene([make_object(technique, **kw)], size=size, msaa=1,
                                      **scene_kw))[..., :3]


def _assert_same(a, b, what, keep: Path | None = None):
    """Window frame ``a`` matches ``b`` (all but 0.2% of pixels within 3 levels); on failure
    both are written to ``keep`` for a look."""
    assert a.shape == b.shape, f"{what}: shape {a.shape} vs {b.shape}"
    diff = np.abs(a.astype(int) - b.astype(int)).max(axis=-1)
    if (diff > 3).mean() >= 0.002 and keep is not None:
        import imageio.v3 as iio
        name = "".join(c if c.isalnum() else "_" for c in what)
        iio.imwrite(keep / f"{name}_window.png", a)
        iio.imwrite(keep / f"{name}_expected.png", b)
    assert (diff > 3).mean() < 0.002, f"{what}: {(diff > 3).mean():.2%} of pixels differ (see {keep})"


def _changed(a, b) -> float:
    return float((np.abs(a.astype(int) - b.astype(int)).max(axis=-1) > 30).mean())


def _coverage(img) -> float:
    bg = np.array([26, 26, 31])   # the default background (0.1, 0.1, 0.12)
    return float((np.abs(img.astype(int) - bg).max(axis=-1) > 8).mean())


@pytest.mark.gpu
def test_window_follows_keys_drag_zoom_resize_and_closes(xvfb, tmp_path, renderer):
    from wgpu_tex.apps.viewer_state import ViewerState
    W, H = 320, 240
    v = ViewerProcess(xvfb, tmp_path, ["view", "carve", "--size", f"{W}x{H}", "--msaa", "1"])
    try:
        v.wait_line("wgpu-tex viewer on")
        carve = v.shot()
        # the window shows what an offscreen render shows: same colours, same orientation
        _assert_same(carve, _offscreen(renderer, "carve", (W, H)), "carve window vs offscreen", tmp_path)

        v.key("3")
        v.wait_line("technique: torus")
        torus = v.shot()
        assert _changed(torus, carve) > 0.2
        _assert_same(torus, _offscreen(renderer, "torus", (W, H)), "torus after key 3", tmp_path)

        v.key("e")
        v.wait_line("technique: mirror")
        mirror = v.shot()
        assert _changed(mirror, torus) > 0.2 and _changed(mirror, carve) > 0.2
        _assert_same(mirror, _offscreen(renderer, "mirror", (W, H)), "mirror after key e", tmp_path)

        v.key("2")
        v.wait_line("technique: carve")
        _assert_same(v.shot(), carve, "back to carve with key 2", tmp_path)

        # space runs the animation (each frame turns the model), space again stops it,
        # r resets the view
        v.key("f", "f", "f")
        v.wait_line("speed: 98.9")            # 45 * 1.3^3 deg/s
        v.key("space")
        v.wait_line("running: running")
        a, b = v.shot(), v.shot()
        assert not np.array_equal(a, b), "running, yet two frames are the same"
        v.key("space")
        v.wait_line("running: stopped")
        c, d = v.shot(), v.shot()
        np.testing.assert_array_equal(c, d, err_msg="stopped, yet the picture moves")
        v.key("r")
        v.wait_line("reset")
        _assert_same(v.shot(), carve, "after r (reset)", tmp_path)

        # a drag from the centre 60 px to the right turns the model as the trackball says
        v.drag(W // 2, H // 2, W // 2 + 60, H // 2)
        turned = v.shot()
        st = ViewerState()
        st.begin_drag(W // 2, H // 2, (W, H))
        st.end_drag(W // 2 + 60, H // 2)
        assert _changed(turned, carve) > 0.05
        _assert_same(turned, _offscreen(renderer, "carve", (W, H), rotate=euler_xyz_degrees(st.rotation)),
                     "carve after the drag", tmp_path)

        # '+' (shift+equal on a US keyboard) zooms in: the model covers more of the window
        v.key("shift+equal")
        v.wait_line("zoom: 1.25")
        zoomed = v.shot()
        assert _coverage(zoomed) > 1.3 * _coverage(turned)
        _assert_same(zoomed, _offscreen(renderer, "carve", (W, H), zoom=1.25,
                                        rotate=euler_xyz_degrees(st.rotation)), "carve after +", tmp_path)
        v.key("minus")
        v.wait_line("zoom: 1")
        _assert_same(v.shot(), turned, "zoomed back out with -", tmp_path)
        v.xdo("mousemove", "--window", v.wid, str(W // 2), str(H // 2))
        v.xdo("click", "4")       # one wheel notch up: 1.1 times closer
        wheeled = v.shot()
        assert _coverage(wheeled) > _coverage(turned)
        _assert_same(wheeled, _offscreen(renderer, "carve", (W, H), zoom=1.1,
                                         rotate=euler_xyz_degrees(st.rotation)), "after wheel", tmp_path)
        v.xdo("click", "5")       # and back

        # resizing: the next frame has the new size and is rendered for it
        v.xdo("windowsize", v.wid, "200", "150")
        small = v.shot()
        assert small.shape[:2] == (150, 200)
        _assert_same(small, _offscreen(renderer, "carve", (200, 150),
                                       rotate=euler_xyz_degrees(st.rotation)), "after resize", tmp_path)

        v.key("question")
        v.wait_line("wgpu-tex viewer keys:")
        v.key("Escape")
        assert v.proc.wait(timeout=WAIT) == 0, v.log
    finally:
        v.close()


@pytest.mark.gpu
def test_course_mode_reads_the_folder_and_says_what_it_replaces(xvfb, tmp_path, renderer, shared_data):
    course = tmp_path / "course"
    course.mkdir()
    shutil.copy(shared_data / "models" / "eight.t", course / "input.t")
    shutil.copy(shared_data / "envmaps" / "campus_probe.ppm", course / "envmap.ppm")
    shots = tmp_path / "shots"
    shots.mkdir()
    W, H = 160, 120
    v = ViewerProcess(xvfb, shots, ["course", str(course), "--technique", "mirror",
                                    "--size", f"{W}x{H}", "--msaa", "1"])
    try:
        v.wait_line("wgpu-tex viewer on")
        said = "\n".join(v.log)
        assert f"course: input.t: {course / 'input.t'}" in said
        assert f"course: envmap.ppm: {course / 'envmap.ppm'}" in said
        assert "tilable.ppm not found" in said and "marble.rgb not found" in said
        _assert_same(v.shot(), _offscreen(renderer, "mirror", (W, H), model=str(course / "input.t"),
                                          texture=str(course / "envmap.ppm")), "course mirror", shots)
        v.key("q")
        assert v.proc.wait(timeout=WAIT) == 0, v.log
    finally:
        v.close()


@pytest.mark.gpu
def test_window_fps_benchmark_runs_and_the_window_draws_the_offscreen_picture(xvfb, tmp_path):
    """bench/window_fps.py (the window path's frame rate, for a native GPU too): it runs
    on a display, writes well-formed results, and each technique's last window frame
    equals an offscreen render of the same state."""
    out = tmp_path / "window_fps.json"
    env = {k: v for k, v in os.environ.items() if k != "WAYLAND_DISPLAY"}
    env.update(DISPLAY=xvfb, PYTHONPATH=str(REPO))
    res = subprocess.run([sys.executable, "bench/window_fps.py", "--seconds", "0.5", "--size", "96",
                          "--json", str(out)], cwd=REPO, env=env, capture_output=True, text=True,
                         timeout=180)
    assert res.returncode == 0, res.stdout + res.stderr
    data = json.loads(out.read_text())
    assert data["meta"]["adapter"] and data["surface_format"] in window.SURFACE_FORMATS
    assert set(data["techniques"]) == {"carve", "mirror", "torus"}
    for tech, r in data["techniques"].items():
        assert r["frames"] > 0 and r["fps"] == pytest.approx(r["frames"] / r["seconds"]), (tech, r)
        assert r["window_vs_offscreen_max"] <= 1, (tech, r)


@pytest.mark.gpu
def test_turntable_mp4_has_its_frames_size_and_duration(renderer, tmp_path):
    """The ``video`` extra's MP4, read back with imageio: 12 frames of 64x48 lasting 1.5 s,
    each closest to the render it encodes (H.264 is lossy); written atomically."""
    from helpers import need_module
    need_module("imageio_ffmpeg", "the video extra, in the test extra")
    import imageio.v2 as iio2
    from wgpu_tex.api import make_object, make_scene
    from wgpu_tex.apps.turntable import render_turntable, write_animation
    scene = make_scene([make_object("torus", rotate=(60, 0, 0))], size=(64, 48), msaa=1)
    images = render_turntable(scene, renderer, 12, progress=False)
    out = tmp_path / "turn.mp4"
    write_animation(out, images, seconds=1.5)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["turn.mp4"]   # no temporary left
    with iio2.get_reader(out, format="FFMPEG") as rd:
        meta = rd.get_meta_data()
        frames = [np.asarray(f) for f in rd]
    assert meta["codec"] == "h264" and meta["size"] == (64, 48)
    assert meta["fps"] == 8.0 and abs(meta["duration"] - 1.5) < 1e-6
    assert len(frames) == 12 and all(f.shape == (48, 64, 3) for f in frames)
    err = np.array([[np.abs(f.astype(int) - im.astype(int)).mean() for im in images]
                    for f in frames])
    assert (err.argmin(axis=1) == np.arange(12)).all(), np.round(err, 1)
    assert err.diagonal().max() < 4.0, err.diagonal()
