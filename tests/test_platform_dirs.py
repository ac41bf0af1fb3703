"""The cache folder is the platform's (platformdirs' ``user_cache_dir``): on macOS
``~/Library/Caches/wgpu_tex``, on Windows ``%LOCALAPPDATA%\\wgpu_tex\\Cache``, on Linux
``$XDG_CACHE_HOME/wgpu_tex`` (else ``~/.cache/wgpu_tex``). macOS and Windows are simulated
here: a fresh interpreter reports ``sys.platform`` as theirs before platformdirs is
imported, with HOME and LOCALAPPDATA pointed at temporary folders."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# Reports the platform as ``PLATFORM`` before platformdirs picks its class; on "Windows" the
# known-folder lookup reads %LOCALAPPDATA% (what the shell API answers on Windows: there is
# no shell32 here). With ``KEEP`` the platform is reported only while platformdirs is
# imported, so that the rest (wgpu's native library) loads as on this machine.
PRELUDE = """
import sys
real, sys.platform = sys.platform, PLATFORM
import platformdirs
if sys.platform == "win32":
    import platformdirs.windows as windows
    windows._RESOLVE_WIN_FOLDER = windows.get_win_folder_from_env_vars
if KEEP:
    sys.platform = real
"""

IN_PROCESS = PRELUDE + """
from wgpu_tex.scene import procedural
procedural.marble_volume(6, 0)          # generated, written to the cache folder
print(procedural.cache_dir())
print(procedural.marble_cache_path(6, 0))
"""

CLI = PRELUDE + """
import runpy
sys.argv = ["wgpu-tex", "render", "carve", "--size", "8", "--msaa", "1", "-o", "x.png"]
runpy.run_module("wgpu_tex", run_name="__main__", alter_sys=True)
"""


def _env(tmp_path: Path, xdg: bool = False) -> dict:
    env = {k: v for k, v in os.environ.items()
           if k not in ("XDG_CACHE_HOME", "LOCALAPPDATA", "WGPU_TEX_NO_WARMUP")}
    env["HOME"] = str(tmp_path / "home")
    env["LOCALAPPDATA"] = str(tmp_path / "AppData" / "Local")
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    if xdg:
        env["XDG_CACHE_HOME"] = str(tmp_path / "xdg")
    (tmp_path / "home").mkdir(exist_ok=True)
    return env


def _run(code: str, platform: str, env: dict, cwd: Path, keep: bool = False,
         timeout: float = 120) -> list[str]:
    head = f"PLATFORM = {platform!r}\nKEEP = {keep!r}\n"
    res = subprocess.run([sys.executable, "-c", head + code], cwd=cwd, env=env,
                         capture_output=True, text=True, timeout=timeout)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "working without the cache" not in res.stderr, res.stderr
    return res.stdout.split()


EXPECTED = {
    "darwin": lambda tmp: tmp / "home" / "Library" / "Caches" / "wgpu_tex",
    "win32": lambda tmp: tmp / "AppData" / "Local" / "wgpu_tex" / "Cache",
    "linux": lambda tmp: tmp / "home" / ".cache" / "wgpu_tex",
}


@pytest.mark.parametrize("platform", sorted(EXPECTED))
def test_cache_files_go_to_the_platform_cache_folder(tmp_path, platform):
    folder, path = _run(IN_PROCESS, platform, _env(tmp_path), tmp_path)
    want = EXPECTED[platform](tmp_path)
    assert Path(folder) == want
    assert Path(path).parent == want and Path(path).is_file()
    written = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("marble_*"))
    assert written == [Path(path).relative_to(tmp_path)]     # nowhere else


@pytest.mark.parametrize("platform", ["linux", "darwin"])
def test_xdg_cache_home_is_honoured(tmp_path, platform):
    """platformdirs reads $XDG_CACHE_HOME on Linux and, when set, on macOS too."""
    folder, path = _run(IN_PROCESS, platform, _env(tmp_path, xdg=True), tmp_path)
    assert Path(folder) == tmp_path / "xdg" / "wgpu_tex" and Path(path).is_file()


def test_windows_ignores_xdg_and_needs_no_home(tmp_path):
    env = _env(tmp_path, xdg=True)
    env.pop("HOME")
    folder, path = _run(IN_PROCESS, "win32", env, tmp_path)
    assert Path(folder) == EXPECTED["win32"](tmp_path) and Path(path).is_file()


@pytest.mark.gpu
@pytest.mark.slow
@pytest.mark.parametrize("platform", ["darwin", "win32"])
def test_cli_render_caches_in_the_platform_folder(tmp_path, platform):
    """``wgpu-tex render carve`` with platformdirs answering as on macOS / Windows: the
    marble volume and the cffi parse cache land in that platform's cache folder."""
    _run(CLI, platform, _env(tmp_path), tmp_path, keep=True, timeout=300)
    assert (tmp_path / "x.png").is_file()
    want = EXPECTED[platform](tmp_path)
    assert any(want.glob("marble_*.rgb")), sorted(tmp_path.rglob("*"))
    assert any((want / "cparse").iterdir()), sorted(tmp_path.rglob("*"))   # gpu/warmup.py
    assert not (tmp_path / "home" / ".cache").exists()
