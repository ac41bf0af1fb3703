"""``wgpu-tex batch`` loses nothing and lets nothing out (issue 29): it removes only its
own stale temporaries, a manifest writes only inside its folder (unless
--allow-outside), templates, views and --jobs are bounded and refused in one line before
any rendering, workers die with a killed driver, an unreachable dask scheduler is one
line naming it."""
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from wgpu_tex.apps import batch as B
from wgpu_tex.io import atomic

SIZE = "24x24"


def run_batch(cwd, *args, timeout=300, env=None):
    return subprocess.run([sys.executable, "-m", "wgpu_tex", "batch", "--quiet", *args],
                          cwd=cwd, capture_output=True, text=True, timeout=timeout,
                          env=None if env is None else {**os.environ, **env})


def one_line(res) -> str:
    """The refusal: exit status 2, exactly one line on stderr, no traceback."""
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2, (res.returncode, res.stderr)
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    return lines[0]


def killed_writer_temporary(folder: Path) -> Path:
    """What a process killed inside io.atomic leaves: its own temporary, its pid gone."""
    code = textwrap.dedent(f"""
        import os, sys
        from wgpu_tex.io.atomic import atomic_path
        with atomic_path({str(folder / 'torus_0.png')!r}) as tmp:
            open(tmp, 'wb').write(b'half an image')
            print(tmp.name, flush=True)
            os._exit(9)                      # killed mid-write: no cleanup runs
    """)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60)
    left = folder / res.stdout.strip()
    assert res.returncode == 9 and left.is_file() and atomic.temp_owner(left.name), res
    return left


FOREIGN = {".thesis.tmp.docx": b"my thesis", ".notes.probe": b"my notes",
           ".torus_0.k2j4x9.tmp.png": b"someone's", ".wgpu_tex-notours.tmp.png": b"x",
           "notes.probe.txt": b"n"}


# -- 1. only our own stale temporaries are removed -----------------------------------------
@pytest.mark.gpu
def test_users_files_survive_and_only_our_stale_temporary_goes(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    for name, data in FOREIGN.items():
        (out / name).write_bytes(data)
    dead = killed_writer_temporary(out)
    # a live writer's fresh temporary (this test process's): not stale, must stay
    live = atomic._create_temp(out, ".tmp.png")
    args = ["torus", "--views", "2", "-o", "out/torus_{view}.png", "--set", f"size={SIZE}"]
    res = run_batch(tmp_path, *args)
    assert res.returncode == 0, res.stderr
    assert "2 rendered" in res.stdout
    assert not dead.exists(), "the killed writer's own temporary was not cleaned"
    assert live.exists(), "a live writer's temporary was removed"
    for name, data in FOREIGN.items():
        assert (out / name).read_bytes() == data, name
    # every job skipped: still nothing of the user's is touched, a new dead temporary goes
    dead = killed_writer_temporary(out)
    res = run_batch(tmp_path, *args)
    assert res.returncode == 0 and "0 rendered, 2 skipped" in res.stdout, res
    assert not dead.exists()
    for name, data in FOREIGN.items():
        assert (out / name).read_bytes() == data, name
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [*FOREIGN, live.name, "torus_0.png", "torus_1.png"])
    live.unlink()


def test_stale_means_our_name_and_a_gone_writer_or_old(tmp_path):
    live = atomic._create_temp(tmp_path, ".tmp.png")           # this process: alive
    assert not B.is_stale_temporary(live)
    assert B.is_stale_temporary(live, now=time.time() + B.STALE_SECONDS + 60)
    host = "000000" if atomic.host_tag() != "000000" else "111111"
    other_host = tmp_path / f".wgpu_tex-{host}-1-{'a' * 16}.probe"
    other_host.write_bytes(b"")
    assert not B.is_stale_temporary(other_host)                # maybe alive elsewhere
    assert B.is_stale_temporary(other_host, now=time.time() + B.STALE_SECONDS + 60)
    user = tmp_path / ".thesis.tmp.docx"
    user.write_bytes(b"x")
    os.utime(user, (0, 0))                                     # old, but not ours
    assert not B.is_stale_temporary(user)
    folder = tmp_path / "dir"
    folder.mkdir()
    dead = killed_writer_temporary(folder)
    assert B.remove_stale_temporaries(folder) == [dead] and not dead.exists()
    assert B.remove_stale_temporaries(tmp_path) == [] and live.exists() and user.exists()


def test_temporaries_carry_the_marker(tmp_path):
    seen = []
    with atomic.atomic_path(tmp_path / "a.png") as tmp:
        seen.append(tmp.name)
        tmp.write_bytes(b"png")
    assert atomic.temp_owner(seen[0]) == (atomic.host_tag(), os.getpid())
    assert seen[0].startswith(".wgpu_tex-") and seen[0].endswith(".tmp.png")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.png"]
    for name in FOREIGN:
        assert atomic.temp_owner(name) is None, name


# -- 2. a manifest writes inside its folder ------------------------------------------------
@pytest.mark.parametrize("cell", ["../x.png", "{abs}", "~/x.png", "out/../../x.png"])
def test_manifest_output_outside_its_folder_is_refused(tmp_path, cell):
    sub, home = tmp_path / "sub", tmp_path / "home"      # ~ is a HOME of the test's own
    sub.mkdir()
    home.mkdir()
    cell = cell.format(abs=tmp_path / "x.png")
    (sub / "m.csv").write_text("technique,output,size\n"
                               f"torus,out/fine.png,{SIZE}\n"
                               f"torus,{cell},{SIZE}\n")
    line = one_line(run_batch(tmp_path, "sub/m.csv", env={"HOME": str(home)}))
    assert "m.csv row 2 (line 3)" in line and f"column 'output' = '{cell}'" in line, line
    assert "--allow-outside" in line
    # refused before any rendering: not even the good row's output was written
    assert not (sub / "out").exists() and not (tmp_path / "x.png").exists()
    assert list(home.iterdir()) == []


def test_extra_outputs_and_abbreviations_and_other_cells_are_checked(tmp_path):
    for row, named in [('{"technique":"torus","output":"a.png","depth":"../d.npy"}',
                        "column 'depth' = '../d.npy'"),
                       ('{"technique":"torus","outp":"../a.png"}', "column 'outp'"),
                       ('{"technique":"carve","output":"a.png",'
                        '"volume_size":"8 8 8 --output=../b.png"}', "option --output")]:
        (tmp_path / "m.jsonl").write_text(row + "\n")
        line = one_line(run_batch(tmp_path, "m.jsonl"))
        assert "m.jsonl row 1 (line 1)" in line and named in line, line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.jsonl"]


@pytest.mark.gpu
def test_allow_outside_lets_it_write(tmp_path):
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "m.csv").write_text(f"technique,output,size\ntorus,../x.png,{SIZE}\n")
    res = run_batch(tmp_path, "sub/m.csv", "--allow-outside")
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "x.png").is_file()
    # a --set output on the command line is the user's: it may name any folder
    (sub / "n.csv").write_text(f"technique,size\ntorus,{SIZE}\n")
    res = run_batch(tmp_path, "sub/n.csv", "--set", "output=elsewhere/{row}.png")
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "elsewhere" / "1.png").is_file()


def test_api_rows_with_base_stay_inside(tmp_path):
    with pytest.raises(B.Refusal, match="job 1: column 'output' = '../x.png'"):
        list(B.batch([{"technique": "torus", "output": "../x.png"}], base=str(tmp_path)))


# -- 3. bounds before work -----------------------------------------------------------------
@pytest.mark.parametrize("template, limit", [("{view:1000000000}", "format width 1000000000"),
                                             ("{row:>99999999999}", "format width 99999999999")])
def test_huge_format_width_refused_quickly(tmp_path, template, limit):
    (tmp_path / "m.csv").write_text(f"technique,output,views\ntorus,out/{template}.png,2\n")
    # refused from the template before any formatting: the message names the width (the
    # subprocess's timeout guards against the old expansion's minutes; no timing asserted)
    line = one_line(run_batch(tmp_path, "m.csv", timeout=60))
    assert "m.csv row 1 (line 2)" in line and limit in line and "limit of 32" in line, line
    line = one_line(run_batch(tmp_path, "torus", "-o", f"out/{template}.png", timeout=60))
    assert line.startswith("wgpu-tex: error: -o ") and "limit of 32" in line, line
    assert not (tmp_path / "out").exists()


def test_template_checks():
    for ok in ["out/{model}_{technique}_{view}.png", "{view:02d}.png", "{row:>4}.png",
               "{view:_<5d}.png", "{model:s}{{literal}}.png", "{view:32}.png", "plain.png"]:
        B.check_template(ok)
    for bad, why in [("{view:33}", "limit of 32"), ("{model.__class__}", "unknown field"),
                     ("{0}", "unknown field"), ("{}", "unknown field"),
                     ("{view!r}", "no conversions"), ("{view:{row}}", "not allowed"),
                     ("{view:,}", "not allowed"), ("{view:.3}", "not allowed"),
                     ("{view:/>5}", "not allowed"), ("{view", "brace"),
                     ("{view:" + "9" * 5000 + "}", "limit of 32")]:
        with pytest.raises(B.Refusal, match=why):
            B.check_template(bad)


@pytest.mark.parametrize("args, limit", [
    (["--jobs", "0"], "--jobs must be from 1 to 64, got 0"),
    (["--jobs", "-1"], "--jobs must be from 1 to 64, got -1"),
    (["--jobs", "65"], "--jobs must be from 1 to 64, got 65"),
    (["--views", "0"], "--views must be a whole number from 1 to 100000"),
    (["--views", "100001"], "--views must be a whole number from 1 to 100000")])
def test_jobs_and_views_bounds(tmp_path, args, limit):
    line = one_line(run_batch(tmp_path, "torus", "-o", "out/{view}.png", *args, timeout=60))
    assert limit in line, line
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("views", ["0", "-3", "100001", "1e9", "9" * 40])
def test_manifest_views_bounds(tmp_path, views):
    (tmp_path / "m.csv").write_text(f"technique,output,views\ntorus,out/{{view}}.png,{views}\n")
    line = one_line(run_batch(tmp_path, "m.csv", timeout=60))
    assert "m.csv row 1 (line 2): views must be a whole number from 1 to 100000" in line, line


def test_api_workers_bound():
    with pytest.raises(B.Refusal, match="--jobs must be from 1 to 64, got 0"):
        list(B.batch([["torus", "-o", "never.png"]], workers=0))


# -- 4. workers die with their driver ------------------------------------------------------
@pytest.mark.gpu
@pytest.mark.slow
def test_kill_9_of_the_driver_leaves_no_worker(tmp_path):
    psutil = pytest.importorskip("psutil")
    proc = subprocess.Popen([sys.executable, "-m", "wgpu_tex", "batch", "--quiet", "carve",
                             "mirror", "--views", "400", "-o", "out/{technique}_{view}.png",
                             "--set", "size=192", "--jobs", "2"], cwd=tmp_path,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    everyone = []
    try:
        parent = psutil.Process(proc.pid)
        workers, deadline = [], time.monotonic() + 120
        out = tmp_path / "out"
        while time.monotonic() < deadline and proc.poll() is None:
            workers = [p for p in parent.children(recursive=True)
                       if "spawn_main" in " ".join(p.cmdline())]
            # the workers are up and rendering (their initializer has run)
            if len(workers) >= 2 and out.is_dir() and any(
                    not p.name.startswith(".") for p in out.iterdir()):
                break
            time.sleep(0.05)
        assert proc.poll() is None, "the batch ended before it could be killed"
        assert len(workers) >= 2, "no worker processes seen"
        everyone = parent.children(recursive=True)
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)

        def alive(p):
            try:
                return p.is_running() and p.status() != psutil.STATUS_ZOMBIE
            except psutil.NoSuchProcess:
                return False
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and any(map(alive, everyone)):
            time.sleep(0.05)
        left = [(p.pid, p.cmdline()) for p in everyone if alive(p)]
        assert not left, f"still running after the driver was killed: {left}"
    finally:
        if proc.poll() is None:
            proc.kill()
        for p in everyone:                  # never leave them behind, pass or fail
            try:
                p.kill()
            except psutil.Error:
                pass


# -- 5. an unreachable dask scheduler ------------------------------------------------------
def test_unreachable_dask_address_is_one_line_quickly(tmp_path):
    pytest.importorskip("distributed")
    res = run_batch(tmp_path, "torus", "-o", "out/x.png", "--executor", "dask",
                    "--address", "tcp://127.0.0.1:1", timeout=120)   # a hang fails here
    line = one_line(res)
    assert "tcp://127.0.0.1:1" in line and f"within {B.DASK_CONNECT_TIMEOUT} s" in line, line
    assert B.DASK_CONNECT_TIMEOUT <= 10
