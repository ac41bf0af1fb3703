"""The WGSL sources: where they are (inside the package in a wheel, the top-level
``wgsl/`` in a checkout) and how a render shader is assembled (common.wgsl first)."""
from __future__ import annotations

from pathlib import Path

from wgpu_tex.errors import GPUError


def wgsl_dir() -> Path:
    """The folder holding the WGSL files: inside the package in a wheel, the top-level
    ``wgsl/`` in a source checkout or editable install."""
    here = Path(__file__).resolve().parent.parent
    for cand in (here / "wgsl", here.parent / "wgsl"):
        if (cand / "common.wgsl").is_file():
            return cand
    raise GPUError(f"WGSL shaders not found next to {here} (looked in wgsl/ and ../wgsl/)")


def shader_source(name: str, with_common: bool = True) -> tuple[str, int]:
    """WGSL source of ``name`` (common.wgsl prepended), and the number of lines prepended.
    ``name`` is a file in :func:`wgsl_dir`, or an absolute path (a technique that lives
    outside the package)."""
    d = wgsl_dir()
    path = Path(name) if Path(name).is_absolute() else d / name
    try:
        src = path.read_text()
    except OSError as exc:
        raise GPUError(f"WGSL {name}: cannot read {path}: {exc.strerror or exc}") from None
    if not with_common:
        return src, 0
    common = (d / "common.wgsl").read_text()
    if not common.endswith("\n"):
        common += "\n"
    return common + src, common.count("\n")
