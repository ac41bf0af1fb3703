"""The command line's conventions (issue 32): -v/-q before or after the command, exit
statuses (2 usage, 65 invalid input file, 66 missing input file), ``-o -`` to stdout,
``--json``, shell completion from the real parser, progress on long waits (a TTY's
spinner or lines, at most one line elsewhere, none with -q)."""
from __future__ import annotations

import argparse
import fcntl
import io
import json
import os
import pty
import re
import select
import shutil
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from wgpu_tex.apps import cli, options
from wgpu_tex.errors import EX_DATAERR, EX_NOINPUT, BadInputError, InputFileError

WGPU_TEX = [sys.executable, "-m", "wgpu_tex"]
TINY = ["--size", "8", "--msaa", "1"]


@pytest.fixture(autouse=True)
def _reset_flags():
    yield
    options.QUIET = False
    options.STATUS_TO_STDERR = False


def _run(args, **kw):
    return subprocess.run(WGPU_TEX + args, capture_output=True, timeout=180, **kw)


def _run_with_tty(args, which: str, cwd=None):
    """Run wgpu-tex with ``which`` ("stdout" or "stderr") a pseudo-terminal; returns
    (status, what the terminal got, the other stream)."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # 100 columns
    streams = {"stdout": subprocess.PIPE, "stderr": subprocess.PIPE, which: slave}
    proc = subprocess.Popen(WGPU_TEX + args, stdin=subprocess.DEVNULL, cwd=cwd, **streams)
    os.close(slave)
    got = b""
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        ready, _, _ = select.select([master], [], [], 0.2)
        if ready:
            try:
                chunk = os.read(master, 65536)
            except OSError:      # EIO: the other side is closed
                break
            if not chunk:
                break
            got += chunk
        elif proc.poll() is not None:
            break
    os.close(master)
    other = (proc.stderr if which == "stdout" else proc.stdout).read()
    return proc.wait(timeout=60), got.decode(errors="replace"), other.decode(errors="replace")


# -- -v / -q on either side of the command ---------------------------------------------

def _verbosity(monkeypatch, argv):
    seen = {}
    monkeypatch.setattr(cli, "_set_verbosity", lambda v, q: seen.update(v=v, q=q))
    monkeypatch.setattr(cli, "cmd_info", lambda args: None)
    assert cli.main(argv) == 0
    return seen["v"], seen["q"]


@pytest.mark.parametrize("argv, verbose, quiet", [
    (["info"], 0, False),
    (["-v", "info"], 1, False),
    (["info", "-v"], 1, False),
    (["-v", "info", "-v"], 2, False),
    (["info", "-vv"], 2, False),
    (["-q", "info"], 0, True),
    (["info", "-q"], 0, True),
    (["info", "--quiet", "--verbose"], 1, True),
])
def test_v_and_q_before_or_after_the_command(monkeypatch, argv, verbose, quiet):
    assert _verbosity(monkeypatch, argv) == (verbose, quiet)


def test_every_command_takes_v_and_q():
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, command in sub.choices.items():
        flags = command._option_string_actions
        for flag in ("-v", "--verbose", "-q", "--quiet"):
            assert flag in flags, f"{name} lacks {flag}"


@pytest.mark.gpu
def test_q_after_render_prints_nothing_and_v_after_render_logs(tmp_path):
    args = ["render", "carve", *TINY, "-o", str(tmp_path / "x.png")]
    quiet = _run(args + ["-q"], text=True)
    assert quiet.returncode == 0 and quiet.stdout == "", quiet.stderr
    loud = _run(args + ["-vv"], text=True)
    assert loud.returncode == 0 and "wgpu: INFO" in loud.stderr and "wrote" in loud.stdout


def _manifest(tmp_path, rows=("carve",)):
    text = "technique,output,size,msaa\n" + "".join(
        f"{t},out/{i}.png,8,1\n" for i, t in enumerate(rows))
    (tmp_path / "m.csv").write_text(text)
    return str(tmp_path / "m.csv")


@pytest.mark.gpu
@pytest.mark.parametrize("where", ["before", "after", "none"])
def test_q_silences_the_batch_progress_bar_on_a_terminal(tmp_path, where):
    args = ["batch", _manifest(tmp_path), "--force"]
    args = {"before": ["-q", *args], "after": [*args, "-q"], "none": args}[where]
    code, err, out = _run_with_tty(args, "stderr", cwd=tmp_path)
    assert code == 0, err
    assert "1 rendered" in out
    bar = re.search(r"batch:\s*\d+%", err)
    assert (bar is None) == (where != "none"), err


@pytest.mark.gpu
@pytest.mark.parametrize("quiet", [True, False])
def test_q_silences_the_turntable_progress_bar_on_a_terminal(tmp_path, quiet):
    args = ["turntable", "carve", "--frames", "2", *TINY, "-o", str(tmp_path / "t.gif")]
    code, err, out = _run_with_tty((["-q"] if quiet else []) + args, "stderr")
    assert code == 0, err
    assert ("turntable:" in err) != quiet, err
    assert ("wrote" in out) != quiet, out


def test_batch_and_turntable_bars_follow_q(monkeypatch, tmp_path):
    """The bar's ``disable``: True with -q (either side), None (a terminal only) without."""
    import tqdm
    from wgpu_tex.apps import batch
    seen = []

    class Bar(tqdm.tqdm):
        def __init__(self, *a, **kw):
            seen.append(kw.get("disable"))
            kw["disable"] = True
            super().__init__(*a, **kw)
    monkeypatch.setattr(tqdm, "tqdm", Bar)
    monkeypatch.setattr(batch, "batch", lambda *a, **kw: iter(()))
    m = _manifest(tmp_path)
    for argv, want in ((["-q", "batch", m], True), (["batch", m, "-q"], True),
                       (["batch", m], None)):
        assert cli.main(argv) == 0
        assert seen.pop() is want, argv


# -- exit statuses ----------------------------------------------------------------------

def test_exit_statuses_are_documented_everywhere(capsys):
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    text = capsys.readouterr().out
    source = Path(cli.__file__).read_text()
    block = source[source.index("# Exit statuses"):source.index("EXIT_OK =")]
    for code in (0, 1, 2, 3, 4, 65, 66, 70, 130, 141):
        assert code in cli.EXIT_STATUSES
        assert re.search(rf"^\s+{code}\s+\S", text, re.M), f"--help lacks {code}"
        assert re.search(rf"\b{code}\b", block), f"the comment block lacks {code}"
    assert set(cli.EXIT_STATUSES) == {0, 1, 2, 3, 4, 65, 66, 70, 130, 141}
    assert "EX_NOINPUT" in text and "EX_DATAERR" in text
    assert "65" in cli.__doc__ or "EXIT_STATUSES" in cli.__doc__


def _status(capsys, argv):
    code = cli.main(argv)
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err
    return code, err


@pytest.mark.parametrize("flag, tech", [("--model", "carve"), ("--envmap", "mirror"),
                                        ("--texture", "torus"), ("--volume", "carve")])
def test_missing_or_unreadable_input_is_66(tmp_path, capsys, flag, tech):
    out = str(tmp_path / "x.png")
    missing = tmp_path / "missing.t"
    code, err = _status(capsys, ["render", tech, flag, str(missing), "-o", out])
    assert code == EX_NOINPUT == 66 and str(missing) in err
    folder = tmp_path / "folder.ppm"
    folder.mkdir()
    code, err = _status(capsys, ["render", tech, flag, str(folder), "-o", out])
    assert code == 66 and str(folder) in err


@pytest.mark.parametrize("flag, tech, name, data", [
    ("--model", "carve", "bad.t", b"2 3\n0 1 2\n0 1 7\n0 0 0 1 0 0 0 1 0\n"),
    ("--envmap", "mirror", "bad.ppm", b"P6\n2 2\n255\n" + bytes(5)),
    ("--texture", "torus", "bad.png", b"this is not an image\n"),
    ("--volume", "carve", "bad.rgb", bytes(100)),
])
def test_invalid_input_file_is_65(tmp_path, capsys, flag, tech, name, data):
    path = tmp_path / name
    path.write_bytes(data)
    code, err = _status(capsys, ["render", tech, flag, str(path), "-o", str(tmp_path / "x.png")])
    assert code == EX_DATAERR == 65 and str(path) in err


def test_usage_and_outputs_stay_2(tmp_path, capsys, monkeypatch):
    assert _status(capsys, ["render", "carve", "--background", "2,0,0",
                            "-o", str(tmp_path / "x.png")])[0] == 2
    assert _status(capsys, ["render", "carve", "-o", str(tmp_path / "x.xyz")])[0] == 2
    folder = tmp_path / "out.png"
    folder.mkdir()                      # an output that is a folder: not an input file
    assert _status(capsys, ["render", "carve", "-o", str(folder)])[0] == 2
    assert _status(capsys, ["render", "carve", "--model", "builtin:nosuch",
                            "-o", str(tmp_path / "x.png")])[0] == 2
    image = tmp_path / "t.png"               # a valid input over a limit the options set
    iio.imwrite(image, np.zeros((64, 64, 3), np.uint8))
    for limit in (["--max-pixels", "100"], ["--max-memory", "40K"], []):
        monkeypatch.setenv("WGPU_TEX_MAX_PIXELS", "67108864")   # the flags set these
        monkeypatch.setenv("WGPU_TEX_MAX_MEMORY", "1G")
        argv = [*limit, "render", "torus", "--texture", str(image), *TINY,
                "-o", str(tmp_path / "x.png")]
        if not limit:
            assert cli.main(argv) == 0
            continue
        code, err = _status(capsys, argv)
        assert code == 2 and limit[0] in err, err


def test_batch_manifest_missing_66_invalid_65(tmp_path, capsys):
    assert _status(capsys, ["batch", str(tmp_path / "none.csv")])[0] == 66
    bad = tmp_path / "bad.csv"
    bad.write_text("model,output\nx.t,y.png\n")     # no technique column
    assert _status(capsys, ["batch", str(bad)])[0] == 65


def test_input_file_error_kinds(tmp_path, capsys, monkeypatch):
    assert InputFileError("gone", "a.t", kind="missing").exit_status == 66
    assert InputFileError("bad", "a.t").exit_status == 65
    assert isinstance(InputFileError("bad", "a.t"), BadInputError)
    with pytest.raises(ValueError):
        InputFileError("x", "a.t", kind="odd")

    def fail(args):
        raise InputFileError("unreadable", tmp_path / "q.bin", kind="missing")
    monkeypatch.setattr(cli, "cmd_info", fail)
    assert cli.main(["info"]) == 66


@pytest.mark.gpu
def test_statuses_from_a_real_process(tmp_path):
    bad = tmp_path / "bad.t"
    bad.write_text("2 3\n0 1 2\n0 1 7\n0 0 0\n1 0 0\n0 1 0\n")
    out = str(tmp_path / "x.png")
    assert _run(["render", "carve", "--model", str(bad), "-o", out]).returncode == 65
    assert _run(["render", "carve", "--model", str(tmp_path / "no.t"), "-o", out]).returncode == 66
    assert _run(["render", "nosuch", "-o", out]).returncode == 2


# -- -o - ---------------------------------------------------------------------------------

@pytest.mark.gpu
def test_dash_output_writes_the_png_to_stdout(tmp_path):
    ref = tmp_path / "ref.png"
    assert _run(["render", "carve", "--size", "16", "--msaa", "1", "-o", str(ref)]).returncode == 0
    p = _run(["render", "carve", "--size", "16", "--msaa", "1", "--explain", "-o", "-"])
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith(b"\x89PNG\r\n\x1a\n")
    assert np.array_equal(iio.imread(io.BytesIO(p.stdout), extension=".png"), iio.imread(ref))
    err = p.stderr.decode()
    assert "wrote the PNG to stdout (16x16)" in err and "draw:0:carve" in err  # status: stderr
    probe = _run(["make-probe", "--size", "8", "-o", "-"])
    assert probe.returncode == 0 and iio.imread(io.BytesIO(probe.stdout)).shape[:2] == (8, 8)


@pytest.mark.gpu
def test_dash_output_refuses_a_terminal(tmp_path):
    code, got, err = _run_with_tty(["render", "carve", *TINY, "-o", "-"], "stdout")
    assert code == 2, err
    assert "\x89PNG" not in got
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "terminal" in lines[0] and "pipe" in lines[0], err


def test_dash_output_and_json_conflict(capsys):
    code, err = _status(capsys, ["render", "carve", *TINY, "--json", "-o", "-"])
    assert code == 2 and "--json" in err


# -- --json ---------------------------------------------------------------------------------

@pytest.mark.gpu
def test_info_json(capsys):
    assert cli.main(["info", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["adapters"] and all("summary" in a for a in doc["adapters"])
    assert doc["selected"]["summary"] and doc["selected"]["backend"]


@pytest.mark.gpu
def test_explain_json_is_the_plan(tmp_path, capsys):
    out = tmp_path / "e.png"
    assert cli.main(["render", "carve", *TINY, "--explain", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert cli.main(["render", "carve", *TINY, "--explain", "--json", "-o", str(out)]) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)              # one document: the 'wrote' line is on stderr
    assert "wrote" in captured.err
    plan = doc["plan"]
    names = [p["name"] for p in plan["run"]]
    assert names and all(f"{n:<24}" in text for n in names)
    assert all(p["why"] and p["kind"] for p in plan["run"])
    assert plan["run"][-1]["requested_outputs"]           # the readback writes the image
    assert any(c["name"] == "make:hills" and "no requested output" in c["why"]
               for c in plan["culled"])
    assert doc["written"] == [{"what": "image", "path": str(out)}]


@pytest.mark.gpu
def test_batch_json_summary(tmp_path):
    (tmp_path / "m.csv").write_text("technique,output,size,msaa,model\n"
                                    "carve,a.png,8,1,\ncarve,b.png,8,1,missing.t\n")
    p = _run(["batch", "m.csv", "--json", "-q"], cwd=tmp_path, text=True)
    assert p.returncode == 1, p.stderr
    doc = json.loads(p.stdout)
    assert (doc["total"], doc["rendered"], doc["skipped"], doc["failed"]) == (2, 1, 0, 1)
    assert doc["seconds"] > 0
    (fail,) = doc["failures"]
    assert fail["row"] == 2 and "missing.t" in fail["reason"]


# -- completion -------------------------------------------------------------------------------

@pytest.mark.parametrize("shell", ["bash", "zsh", "fish", "tcsh"])
def test_completion_scripts_come_from_the_parser(capsys, shell):
    pytest.importorskip("shtab")
    assert cli.main(["completion", shell]) == 0
    script = capsys.readouterr().out
    words = ("render", "make-volume", "completion") + (() if shell == "tcsh" else ("--max-error",))
    for word in words:                      # shtab's tcsh script completes positionals only
        assert word in script, (shell, word)
    if shell == "bash" and shutil.which("bash"):
        check = subprocess.run(["bash", "-n"], input=script, text=True, capture_output=True)
        assert check.returncode == 0, check.stderr


def test_completion_refuses_an_unknown_shell(capsys):
    assert cli.main(["completion", "csh"]) == 2


# -- progress ---------------------------------------------------------------------------------

@pytest.fixture
def tty(monkeypatch):
    monkeypatch.setattr(options, "is_tty", lambda stream=None: True)


def test_waiting_spins_on_a_terminal_and_clears(tty, monkeypatch, capsys):
    monkeypatch.setattr(options, "SPINNER_AFTER", 0.0)
    with options.waiting("working"):
        time.sleep(0.35)
    err = capsys.readouterr().err
    assert err.count("\r") >= 3 and "working" in err and " s" in err
    assert err.endswith("\r\x1b[K") and "\n" not in err


def test_waiting_elsewhere_says_one_line_and_nothing_for_a_short_wait(monkeypatch, capsys):
    monkeypatch.setattr(options, "is_tty", lambda stream=None: False)
    with options.waiting("quick"):
        pass
    assert capsys.readouterr().err == ""
    monkeypatch.setattr(options, "PROGRESS_AFTER", 0.05)
    with options.waiting("slow"):
        time.sleep(0.4)
    assert capsys.readouterr().err == "wgpu-tex: slow ...\n"


def test_waiting_is_silent_with_q(tty, monkeypatch, capsys):
    monkeypatch.setattr(options, "SPINNER_AFTER", 0.0)
    options.QUIET = True
    with options.waiting("working"):
        time.sleep(0.2)
    assert capsys.readouterr().err == ""


@pytest.mark.gpu
def test_make_volume_shows_progress(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(options, "is_tty", lambda stream=None: False)
    monkeypatch.setattr(options, "PROGRESS_AFTER", 0.0)
    out = tmp_path / "m.rgb"
    assert cli.main(["make-volume", "--size", "8", "4", "2", "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") <= 1 and "generating the 8x4x2 marble volume" in err
    assert cli.main(["-q", "make-volume", "--size", "8", "4", "2", "-o", str(out)]) == 0
    assert capsys.readouterr().err == ""


@pytest.mark.gpu
def test_verify_says_a_line_per_candidate(tmp_path, tty, capsys):
    argv = ["render", "carve", "--size", "48", "--max-error", "6", "--verify",
            "-o", str(tmp_path / "v.png")]
    assert cli.main(argv) == 0
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("  measured ")]
    assert lines and all("levels RMS" in ln for ln in lines)
    assert any("within the budget" in ln for ln in lines)
    assert cli.main(["-q", *argv]) == 0
    assert "measured" not in capsys.readouterr().err


@pytest.mark.gpu
def test_a_large_mesh_says_loading_on_a_terminal(tmp_path, monkeypatch, capsys):
    mesh = tmp_path / "tri.t"
    mesh.write_text("1 3\n0 1 2\n0 0 0\n1 0 0\n0 1 0\n")
    argv = ["render", "carve", "--model", str(mesh), *TINY, "-o", str(tmp_path / "x.png")]
    monkeypatch.setattr(options, "LARGE_MESH_BYTES", 10)
    monkeypatch.setattr(options, "is_tty", lambda stream=None: False)
    assert cli.main(argv) == 0
    assert "loading" not in capsys.readouterr().err        # not on a non-terminal
    monkeypatch.setattr(options, "is_tty", lambda stream=None: True)
    assert cli.main(argv) == 0
    assert f"loading {mesh}" in capsys.readouterr().err
    monkeypatch.setattr(options, "LARGE_MESH_BYTES", 20 * 2 ** 20)
    assert cli.main(argv) == 0
    assert "loading" not in capsys.readouterr().err        # a small file: no line
