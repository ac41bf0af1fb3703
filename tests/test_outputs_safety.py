"""Issue 29: the outputs of one command are distinct files written all or nothing, sizes
are checked against the texture limits and the memory budget before anything is
allocated (peak RSS measured in a subprocess), and the API validates as the CLI does."""
from __future__ import annotations

import math
import os
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest

import wgpu_tex
from wgpu_tex.apps import cli, outputs
from wgpu_tex.errors import BadInputError
from wgpu_tex.io import limits

REPO = Path(__file__).resolve().parents[1]
GB = 1 << 30


@pytest.fixture(autouse=True)
def _restore_limits(monkeypatch):
    """--max-memory / --max-pixels set the environment of this process: put it back."""
    monkeypatch.setenv("WGPU_TEX_MAX_MEMORY", "1G")
    monkeypatch.setenv("WGPU_TEX_MAX_PIXELS", "67108864")
    monkeypatch.delenv("WGPU_TEX_MAX_MEMORY")
    monkeypatch.delenv("WGPU_TEX_MAX_PIXELS")


def _error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def _leftovers(folder: Path) -> list[str]:
    """Every file but the outputs' names: temporaries, probes, anything else."""
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


# -- 1. the outputs of one command --------------------------------------------------------

@pytest.mark.parametrize("extra, flags", [
    (["--depth", "o.png", "-o", "o.png"], ("-o/--output", "--depth")),
    (["--normals", "n.png", "--coverage", "n.png", "-o", "x.png"], ("--normals", "--coverage")),
    (["--normals", "sub/../n.png", "--coverage", "./n.png", "-o", "x.png"],
     ("--normals", "--coverage")),
])
def test_two_outputs_with_one_path_are_refused_naming_both_flags(tmp_path, monkeypatch,
                                                                  capsys, extra, flags):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    code = cli.main(["render", "carve", "--size", "8", "--msaa", "1", *extra])
    assert code == 2
    err = _error(capsys)
    assert "same file" in err and all(f in err for f in flags), err
    assert not any(p.suffix in (".png", ".npy") for p in tmp_path.iterdir())  # nothing rendered


def test_a_symlink_to_another_output_is_the_same_file(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "real.png").write_bytes(b"old")
    (tmp_path / "link.png").symlink_to(tmp_path / "real.png")
    assert cli.main(["render", "carve", "--size", "8", "--msaa", "1", "-o", "real.png",
                     "--coverage", "link.png"]) == 2
    err = _error(capsys)
    assert "-o/--output" in err and "--coverage" in err and "same file" in err
    assert (tmp_path / "real.png").read_bytes() == b"old"


def test_names_differing_in_case_follow_the_filesystem(tmp_path):
    a, b = tmp_path / "Out.png", tmp_path / "out.png"
    insensitive = outputs._case_insensitive(tmp_path)
    assert outputs.same_file(a, b) is insensitive
    a.write_bytes(b"x")
    assert os.path.exists(b) is insensitive        # the probe agrees with the filesystem
    assert outputs.same_file(a, a) and outputs.same_file(a, tmp_path / "." / "Out.png")


def test_distinct_outputs_are_all_written(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["-q", "render", "carve", "--size", "8", "--msaa", "1", "-o", "o.png",
                     "--depth", "d.png", "--normals", "n.npy", "--coverage", "c.png"]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.png", "d.png", "d.png.json",
                                                          "n.npy", "o.png"]
    assert np.load("n.npy").shape == (8, 8, 3)


def test_a_failed_write_renames_nothing_and_leaves_no_temporary(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    for name in ("o.png", "d.png"):
        (tmp_path / name).write_bytes(b"before " + name.encode())
    real_save = np.save

    def failing(file, arr, *a, **kw):
        if np.asarray(arr).shape == (8, 8, 4):   # the --float image (normals: 3 channels)
            raise OSError(28, "No space left on device")
        return real_save(file, arr, *a, **kw)
    monkeypatch.setattr(np, "save", failing)
    code = cli.main(["-q", "render", "carve", "--size", "8", "--msaa", "1", "-o", "o.png",
                     "--depth", "d.png", "--normals", "n.npy", "--float", "f.npy"])
    assert code == 2
    assert "no space" in _error(capsys)
    assert (tmp_path / "o.png").read_bytes() == b"before o.png"
    assert (tmp_path / "d.png").read_bytes() == b"before d.png"
    for name in ("n.npy", "f.npy", "d.png.json"):
        assert not (tmp_path / name).exists(), name
    assert _leftovers(tmp_path) == []


@pytest.mark.parametrize("suffix", [".jpg", ".jpeg", ".ppm", ".bmp"])
def test_transparent_to_a_format_without_alpha_is_refused(tmp_path, capsys, suffix):
    out = tmp_path / f"x{suffix}"
    assert cli.main(["render", "carve", "--size", "8", "--transparent", "-o", str(out)]) == 2
    err = _error(capsys)
    assert "--transparent" in err and suffix in err and ".png" in err
    assert not out.exists()


def test_transparent_png_keeps_its_alpha(tmp_path):
    out = tmp_path / "x.png"
    assert cli.main(["-q", "render", "carve", "--size", "16", "--transparent", "-o", str(out)]) == 0
    from PIL import Image
    with Image.open(out) as im:
        assert im.mode == "RGBA"
        assert im.getextrema()[3][0] == 0        # the background is transparent


# -- 2. sizes and memory, checked before allocating ------------------------------------------

def _peak_rss(argv, env=None, timeout=120) -> tuple[int, str, int]:
    """Run ``wgpu-tex ARGV`` in a fresh process: (exit code, stderr, peak RSS in bytes).
    The peak is the child's own memory's high-water mark (Linux: VmHWM of
    /proc/self/status, which starts anew at exec; getrusage's ru_maxrss would carry the
    parent's RSS over the fork and exec, so a big test process would inflate it)."""
    code = ("import resource, sys\n"
            "from wgpu_tex.apps.cli import main\n"
            "rc = main(sys.argv[1:])\n"
            "try:\n"
            "    line = [l for l in open('/proc/self/status') if l.startswith('VmHWM:')][0]\n"
            "    peak = int(line.split()[1]) * 1024\n"
            "except OSError:\n"
            "    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
            "    peak *= 1 if sys.platform == 'darwin' else 1024\n"
            "print('PEAK', peak, file=sys.stderr)\n"
            "sys.exit(rc)\n")
    full_env = {k: v for k, v in os.environ.items()
                if k not in ("WGPU_TEX_MAX_MEMORY", "WGPU_TEX_MAX_PIXELS")}
    full_env.update(env or {})
    proc = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True,
                          cwd=REPO, env=full_env, timeout=timeout)
    lines = proc.stderr.strip().splitlines()
    peak = int(lines[-1].split()[1])
    return proc.returncode, "\n".join(lines[:-1]), peak


def _blank_png(path: Path, width: int, height: int) -> None:
    """A 1-bit grey PNG of width x height, all black, written row by row (a few KB for
    20000^2; nothing of its raster is ever held whole)."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + \
            struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    row = b"\0" * (1 + (width + 7) // 8)
    comp = zlib.compressobj(9)
    idat = b"".join(comp.compress(row) for _ in range(height)) + comp.flush()
    path.write_bytes(b"\x89PNG\r\n\x1a\n"
                     + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 1, 0, 0, 0, 0))
                     + chunk(b"IDAT", idat) + chunk(b"IEND", b""))


@pytest.fixture(scope="module")
def huge_png(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("huge") / "huge.png"
    _blank_png(path, 20000, 20000)
    assert path.stat().st_size < 1 << 20
    return path


def test_a_tiny_png_over_the_texture_limit_is_refused_from_its_header(huge_png, tmp_path):
    rc, err, peak = _peak_rss(["--max-pixels", "500000000", "render", "torus", "--texture",
                               str(huge_png), "--size", "8", "-o", str(tmp_path / "x.png")])
    assert rc == 2, err
    assert "20000x20000" in err and "16384" in err and err.count("\n") == 0, err
    assert peak < 0.5 * GB, peak


def test_a_png_under_the_side_limit_is_refused_by_the_memory_budget(tmp_path):
    path = tmp_path / "big.png"
    _blank_png(path, 16000, 16000)
    argv = ["--max-pixels", "500000000", "render", "torus", "--texture", str(path),
            "--size", "8", "-o", str(tmp_path / "x.png")]
    rc, err, peak = _peak_rss(argv)
    assert rc == 2, err
    assert "--max-memory" in err and "WGPU_TEX_MAX_MEMORY" in err and "16000x16000" in err, err
    assert peak < 0.5 * GB, peak


def test_max_memory_flag_and_env_raise_and_lower_the_budget(tmp_path, capsys):
    path = tmp_path / "t.png"
    _blank_png(path, 64, 64)                 # decoding: 64 * 64 * 12 = 49152 bytes
    out = tmp_path / "x.png"
    base = ["render", "torus", "--texture", str(path), "--size", "8", "--msaa", "1", "-o", str(out)]
    assert cli.main(["--max-memory", "40K", *base]) == 2
    err = _error(capsys)
    assert "40.0 KiB" in err and "--max-memory" in err
    assert not out.exists()
    assert cli.main(["-q", "--max-memory", "64M", *base]) == 0
    assert out.exists()
    os.environ["WGPU_TEX_MAX_MEMORY"] = "1000"
    assert limits.max_memory() == 1000
    with pytest.raises(BadInputError, match="--max-memory"):
        outputs.check_render_size((8, 8), 1)
    os.environ["WGPU_TEX_MAX_MEMORY"] = "lots"
    with pytest.raises(BadInputError, match="WGPU_TEX_MAX_MEMORY"):
        limits.max_memory()
    assert cli.main(["--max-memory", "0", "info"]) == 2
    assert "--max-memory" in _error(capsys)


def test_size_16384_msaa_1_with_a_depth_output_is_refused_before_rendering(tmp_path):
    """The colour image alone tiles (tests/test_tiles.py, the hostile corpus draws the
    16384^2 image in tiles under 1 GiB); a depth output would need the whole frame."""
    out = tmp_path / "x.png"
    rc, err, peak = _peak_rss(["render", "carve", "--size", "16384", "--msaa", "1",
                               "--depth", str(tmp_path / "d.npy"), "-o", str(out)])
    assert rc == 2, err
    assert "16384x16384" in err and "--max-memory" in err, err
    assert peak < 0.5 * GB, peak
    assert not out.exists() and not (tmp_path / "d.npy").exists()


def test_size_over_the_texture_limit_tiles_or_is_refused(tmp_path, capsys):
    side = limits.texture_limit("2d")
    args = ["--max-memory", "1T", "render", "carve", "--size", f"{side + 1}x8", "--msaa", "1"]
    assert cli.main([*args, "--depth", str(tmp_path / "d.npy"),
                     "-o", str(tmp_path / "x.png")]) == 2
    err = _error(capsys)
    assert f"{side + 1}x8" in err and str(side) in err
    assert not (tmp_path / "x.png").exists()
    assert cli.main([*args, "-o", str(tmp_path / "x.png")]) == 0     # the colour: in tiles
    head = (tmp_path / "x.png").read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    assert struct.unpack(">II", head[16:24]) == (side + 1, 8)


def test_the_estimate_counts_what_the_outputs_need():
    plain = outputs.render_bytes((100, 100), 1)
    assert outputs.render_bytes((100, 100), 4) > plain
    assert outputs.render_bytes((100, 100), 1, ("color", "depth")) > plain
    assert outputs.render_bytes((100, 100), 1, transparent=True) > plain
    assert outputs.render_bytes((100, 100), 1, float_image=True) > plain
    assert outputs.render_bytes((200, 100), 1) == 2 * plain


def test_make_volume_1024_cubed_is_refused_under_half_a_gb(tmp_path):
    out = tmp_path / "v.rgb"
    rc, err, peak = _peak_rss(["make-volume", "--size", "1024", "1024", "1024", "-o", str(out)])
    assert rc == 2, err
    assert "1024" in err and "--max-memory" in err, err
    assert peak < 0.5 * GB, peak
    assert not out.exists()


@pytest.mark.gpu
def test_make_volume_memory_is_proportional_to_the_output(tmp_path):
    """The volume is read back and written a slab at a time: the peak grows by the GPU
    texture (host memory on lavapipe, 4 bytes a voxel) and one slab, not by the copies
    the whole-volume readback made (16 bytes a voxel, measured 2.2 GB at 512^3)."""
    small, big = tmp_path / "s.rgb", tmp_path / "b.rgb"
    rc, err, base = _peak_rss(["make-volume", "--size", "8", "8", "8", "-o", str(small)])
    assert rc == 0, err
    rc, err, peak = _peak_rss(["make-volume", "--size", "256", "256", "256", "-o", str(big)],
                              timeout=300)
    assert rc == 0, err
    output = 256 ** 3 * 3
    assert big.stat().st_size == output
    assert peak - base < 2.5 * output, (peak - base) / output


@pytest.mark.gpu
def test_volume_slabs_equal_the_whole_readback():
    from wgpu_tex.gpu.renderer import default_renderer
    from wgpu_tex.scene.solids import SolidTexture
    tex = SolidTexture("marble", (12, 8, 7), seed=3, mipmaps=False)
    r = default_renderer()
    whole = r.read_texture(tex)
    slabs = list(r.read_texture_slabs(tex, max_bytes=1))      # one slice a slab
    assert len(slabs) == 7
    assert np.array_equal(np.concatenate(slabs), whole)
    slabs = list(r.read_texture_slabs(tex, max_bytes=3 * 256 * 8))   # three slices a slab
    assert [s.shape[0] for s in slabs] == [3, 3, 1]
    assert np.array_equal(np.concatenate(slabs), whole)


def test_make_volume_within_the_budget_still_works(tmp_path):
    out = tmp_path / "v.rgb"
    assert cli.main(["-q", "make-volume", "--size", "8", "4", "2", "-o", str(out)]) == 0
    assert out.stat().st_size == 8 * 4 * 2 * 3


def test_turntable_with_a_billion_frames_is_refused_at_once(tmp_path):
    out = tmp_path / "t.gif"
    rc, err, peak = _peak_rss(["turntable", "carve", "--frames", "1000000000", "--size", "8",
                               "-o", str(out)], timeout=60)
    assert rc == 2, err
    assert "--frames" in err and "100000" in err, err
    assert peak < 0.5 * GB, peak
    assert not out.exists()


def test_turntable_frames_times_size_against_the_budget(tmp_path, capsys):
    out = tmp_path / "t.gif"
    assert cli.main(["turntable", "carve", "--frames", "5000", "--size", "256",
                     "-o", str(out)]) == 2
    err = _error(capsys)
    assert "5000 frames" in err and "--max-memory" in err
    assert not out.exists()
    assert cli.main(["-q", "turntable", "carve", "--frames", "2", "--size", "8", "--quiet",
                     "-o", str(out)]) == 0
    assert out.exists()


# -- 3. the API validates like the CLI ------------------------------------------------------

@pytest.mark.parametrize("kw, name", [
    ({"rotate": (math.nan, 0, 0)}, "rotate"),
    ({"rotate": (0, math.inf, 0)}, "rotate"),
    ({"offset": (0, 0, -math.inf)}, "offset"),
    ({"rotate": "10,0,0"}, "rotate"),
    ({"size": True}, "size"),
    ({"size": (8, 8.5)}, "size"),
    ({"light": "bright"}, "light"),
    ({"msaa": True}, "msaa"),
    ({"fovy": math.nan}, "fovy"),
    ({"zoom": "2"}, "zoom"),
    ({"projection": "fisheye"}, "projection"),
    ({"background": "red"}, "background"),
    ({"bogus": 1}, "bogus"),
])
def test_render_refuses_what_the_cli_refuses_naming_the_argument(kw, name):
    with pytest.raises(BadInputError, match=name):
        wgpu_tex.render("carve", **{"size": 8, "msaa": 1, **kw})


def test_an_unknown_keyword_lists_close_matches():
    with pytest.raises(BadInputError, match="lookp.*lookup"):
        wgpu_tex.render("mirror", size=8, lookp="normal")
    with pytest.raises(BadInputError, match="segmnts.*segments"):
        wgpu_tex.make_object("torus", segmnts=(8, 8))
    with pytest.raises(BadInputError, match="bogus"):
        wgpu_tex.make_objects("carve", bogus=1)


def test_another_techniques_option_is_still_ignored():
    obj = wgpu_tex.make_object("carve", lookup="normal", segments=(8, 8))
    assert "lookup" not in obj.params and "segments" not in obj.params
    img = wgpu_tex.render("carve", size=8, msaa=1, lookup="normal", rotate=(10, 20, 0))
    assert img.shape == (8, 8, 4)


def test_make_scene_takes_an_empty_list_and_refuses_other_items():
    assert wgpu_tex.make_scene([]).objects == []
    with pytest.raises(BadInputError, match=r"objects\[0\].*int"):
        wgpu_tex.make_scene([1, 2])
    obj = wgpu_tex.make_object("carve")
    with pytest.raises(BadInputError, match=r"objects\[1\].*'x'"):
        wgpu_tex.make_scene([obj, "x"])
    with pytest.raises(BadInputError, match="list of SceneObject"):
        wgpu_tex.make_scene(obj)
    assert wgpu_tex.make_scene([obj], size=(8, 6)).size == (8, 6)
