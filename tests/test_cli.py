"""The command line: renders what the API renders, explains plans, and fails bad input
with one line and a non-zero status (no traceback)."""
import subprocess
import sys

import imageio.v3 as iio
import numpy as np
import pytest

from wgpu_tex.apps import cli
from wgpu_tex import render

pytestmark = pytest.mark.gpu


def test_help_explains_every_render_option(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["render", "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    for opt in ("--model", "--volume", "--volume-size", "--size", "--rotate", "--projection",
                "--wrap", "--filter", "--no-light", "--background", "--envmap", "--lookup",
                "--radii", "--segments", "--tiles", "--explain"):
        assert opt in out


def test_render_carve_matches_api(tmp_path, capsys, renderer):
    out = tmp_path / "c.png"
    assert cli.main(["render", "carve", "--size", "64x48", "--rotate", "10,20,0", "--msaa", "1",
                     "--explain", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "draw:0:carve" in text and "make:hills: no requested output" in text
    img = iio.imread(out)
    ref = render("carve", size=(64, 48), rotate=(10, 20, 0), msaa=1)
    assert img.shape == (48, 64, 4) and np.array_equal(img, ref)


@pytest.mark.parametrize("args, needle, status", [
    (["render", "carve", "--model", "/nonexistent/model.t"], "/nonexistent/model.t", 66),
    (["render", "carve", "--volume", "/nonexistent.rgb"], "/nonexistent.rgb", 66),
    (["render", "carve", "--background", "2,0,0"], "background", 2),
])
def test_bad_input_exits_with_its_status_and_one_line(tmp_path, capsys, args, needle, status):
    """A missing input file is 66 (EX_NOINPUT), a bad option value a usage error, 2."""
    code = cli.main(args + ["-o", str(tmp_path / "x.png")])
    err = capsys.readouterr().err
    assert code == status
    assert needle in err and len(err.strip().splitlines()) == 1


def test_malformed_mesh_from_a_real_process(tmp_path):
    bad = tmp_path / "bad.t"
    bad.write_text("2 3\n0 1 2\n0 1 7\n0 0 0\n1 0 0\n0 1 0\n")
    p = subprocess.run([sys.executable, "-m", "wgpu_tex", "render", "carve", "--model", str(bad),
                        "-o", str(tmp_path / "x.png")], capture_output=True, text=True, timeout=120)
    assert p.returncode == 65          # EX_DATAERR: the input file is invalid
    assert "Traceback" not in p.stderr
    assert str(bad) in p.stderr and len(p.stderr.strip().splitlines()) == 1


def test_make_volume_writes_raw_marble(tmp_path):
    out = tmp_path / "m.rgb"
    assert cli.main(["make-volume", "--size", "8", "4", "2", "-o", str(out)]) == 0
    assert out.stat().st_size == 3 * 8 * 4 * 2


def test_unwritable_output_suffix_is_refused_before_rendering(tmp_path, capsys):
    from wgpu_tex.gpu.renderer import default_renderer
    frames = default_renderer().counters["frames"]
    assert cli.main(["render", "carve", "-o", str(tmp_path / "x.xyz")]) == 2
    assert "x.xyz" in capsys.readouterr().err
    assert default_renderer().counters["frames"] == frames
    assert cli.main(["render", "carve", "--size", "16", "--msaa", "1", "-o", str(tmp_path / "x.png")]) == 0
    assert default_renderer().counters["frames"] == frames + 1


NO_POSIX = """
import os, sys
sys.modules["resource"] = None      # as on Windows: import resource raises ImportError
sys.modules["fcntl"] = None
if hasattr(os, "getuid"):
    del os.getuid
os.environ.pop("XDG_RUNTIME_DIR", None)
from wgpu_tex.apps import cli
from wgpu_tex.harness import benchmark
assert benchmark.peak_rss_mb() >= 0.0
sys.exit(cli.main(["render", "carve", "--size", "8", "--msaa", "1", "-o", sys.argv[1]]))
"""


def test_cli_renders_without_posix_only_modules(tmp_path):
    out = tmp_path / "x.png"
    res = subprocess.run([sys.executable, "-c", NO_POSIX, str(out)], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert out.is_file() and out.stat().st_size > 0


def test_version_and_a_closed_pipe_end_without_traceback(tmp_path):
    from wgpu_tex import __version__
    res = subprocess.run([sys.executable, "-m", "wgpu_tex", "--version"], capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 0 and res.stdout.strip() == f"wgpu-tex {__version__}"
    proc = subprocess.Popen([sys.executable, "-m", "wgpu_tex", "render", "carve", "--size", "8",
                             "--msaa", "1", "--explain", "-o", str(tmp_path / "y.png")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()                  # the reader is gone before anything is printed
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=120) == 141, err
    assert "Traceback" not in err
    assert (tmp_path / "y.png").stat().st_size > 0   # the image was written first


@pytest.mark.parametrize("tech, flag, value, key", [("carve", "--taps", "2", "taps"),
                                                    ("torus", "--taps", "0", "taps"),
                                                    ("mirror", "--subpixels", "2", "subpixels")])
def test_filter_knobs_render_what_the_api_renders(tmp_path, capsys, renderer, tech, flag, value, key):
    out = tmp_path / "k.png"
    assert cli.main(["render", tech, "--size", "48", flag, value, "-o", str(out)]) == 0
    img = iio.imread(out)
    ref = render(tech, size=48, **{key: int(value)})
    assert np.array_equal(img, ref)
    assert not np.array_equal(ref, render(tech, size=48))        # the knob changes the image


def test_filter_knobs_warn_where_they_do_nothing(tmp_path, capsys, renderer):
    assert cli.main(["render", "carve", "--size", "32", "--subpixels", "2",
                     "-o", str(tmp_path / "a.png")]) == 0
    assert "--subpixels has no effect with carve (only mirror)" in capsys.readouterr().err
    assert cli.main(["render", "mirror", "--size", "32", "--taps", "2",
                     "-o", str(tmp_path / "b.png")]) == 0
    assert "--taps has no effect with mirror (only carve, torus)" in capsys.readouterr().err
    assert cli.main(["render", "mirror", "--subpixels", "5", "-o", str(tmp_path / "c.png")]) == 2
    assert "--subpixels: invalid choice: 5 (choose from 1, 2, 3)" in capsys.readouterr().err


QUICK_EXIT = r"""
import atexit, sys, threading, time
from pathlib import Path
from wgpu_tex.apps.cli import quick_exit
out = Path(sys.argv[1])
atexit.register(lambda: (out / "atexit").write_text("ran"))
def late():
    time.sleep(0.3)
    (out / "thread").write_text("joined")
threading.Thread(target=late).start()
sys.stdout.write("buffered, no newline")
quick_exit(int(sys.argv[2]))
(out / "after").write_text("not reached")
"""


@pytest.mark.parametrize("code", [0, 3])
def test_quick_exit_finishes_what_a_normal_exit_would(tmp_path, code):
    """The command's fast exit still joins running threads, runs atexit handlers and
    flushes stdout, and keeps the status; nothing after it runs."""
    res = subprocess.run([sys.executable, "-c", QUICK_EXIT, str(tmp_path), str(code)],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == code, res.stderr
    assert res.stdout == "buffered, no newline"
    assert (tmp_path / "thread").read_text() == "joined"
    assert (tmp_path / "atexit").read_text() == "ran"
    assert not (tmp_path / "after").exists()


def test_the_command_exits_with_mains_status(tmp_path):
    """``python -m wgpu_tex`` (the quick exit): the usage error's status 2, --help's 0."""
    bad = subprocess.run([sys.executable, "-m", "wgpu_tex", "render", "nosuch"],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "invalid choice" in bad.stderr
    ok = subprocess.run([sys.executable, "-m", "wgpu_tex", "render", "--help"],
                        capture_output=True, text=True, timeout=60)
    assert ok.returncode == 0 and "usage:" in ok.stdout


@pytest.mark.parametrize("exc, code, words", [(MemoryError(), 4, "out of memory"),
                                              (RuntimeError("boom\nsecond line"), 70,
                                               "internal error: RuntimeError: boom second line")])
def test_every_exception_ends_in_one_line_and_its_own_status(monkeypatch, capsys, exc, code, words):
    """Out of memory and our own defects end like bad input: one line on stderr, a
    documented status, no traceback (it comes with -v)."""
    from wgpu_tex.apps import cli

    def fail(args):
        raise exc
    monkeypatch.setattr(cli, "cmd_info", fail)
    assert cli.main(["info"]) == code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err and "Traceback" not in err, err
    if code == 70:
        with pytest.raises(RuntimeError):
            cli.main(["-v", "info"])
