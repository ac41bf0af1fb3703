"""Limits and refusals (issue 19): time and peak memory of ``wgpu-tex`` refusing inputs
beyond the limits (and of the largest inputs it accepts), each case in a fresh process.
Writes the "## Limits and refusals" section of ``bench/stress_report.md`` (the rest of the
report, written by ``bench/stress.py``, is kept; stress.py keeps this section).

    python bench/refusals.py [--out bench/stress_report.md] [--no-render]
"""
from __future__ import annotations

import argparse
import json
import os
import struct
import subprocess
import sys
import tempfile
import zlib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
SECTION = "## Limits and refusals"

RUNNER = """
import json, resource, subprocess, sys, time
t = time.perf_counter()
p = subprocess.run(sys.argv[1:], capture_output=True, text=True)
print(json.dumps({"rc": p.returncode, "s": time.perf_counter() - t,
                  "rss_mib": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024,
                  "err": p.stderr.strip().splitlines()[-1:] }))
"""


def run(argv, env=None) -> dict:
    """One command in a fresh process: status, seconds, its peak RSS, last stderr line."""
    cmd = [sys.executable, "-c", RUNNER, sys.executable, "-m", "wgpu_tex", *argv]
    env = dict(os.environ, PYTHONPATH=str(ROOT), **(env or {}))
    p = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    return json.loads(p.stdout)


def png(width, height, rows: bool = True) -> bytes:
    """An RGB PNG of zero pixels (``rows=False``: a header with an empty image stream)."""
    def chunk(tag, data):
        return (struct.pack(">I", len(data)) + tag + data
                + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF))
    comp = zlib.compressobj(9)
    row = bytes(1 + 3 * width)
    body = b"".join(comp.compress(row) for _ in range(height if rows else 0)) + comp.flush()
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2,
                                                                0, 0, 0))
            + chunk(b"IDAT", body) + chunk(b"IEND", b""))


def sparse(path: Path, head: bytes, size: int) -> Path:
    with open(path, "wb") as f:
        f.write(head)
        f.truncate(size)
    return path


def cases(d: Path, render: bool):
    out = str(d / "o.png")
    (d / "big.png").write_bytes(png(13000, 13000))
    (d / "bomb.png").write_bytes(png(40000, 40000, rows=False))
    sparse(d / "huge.png", png(4, 4), (1 << 30) + 1)
    sparse(d / "sparse.ppm", b"P6\n64 64\n255\n" + bytes(3 * 64 * 64), 8 << 30)
    sparse(d / "v1024.rgb", b"", 3 * 1024 ** 3)
    sparse(d / "v4096.rgb", b"", 3 * 4096 ** 3)
    os.mkfifo(d / "fifo.png")
    (d / "dir.png").mkdir()
    yield ("PNG 13000x13000 (0.5 MB) as a texture", ["render", "torus", "--texture",
                                                     str(d / "big.png"), "--size", "64", "-o", out])
    yield ("PNG header 40000x40000 (60 bytes)", ["render", "torus", "--texture",
                                                  str(d / "bomb.png"), "--size", "64", "-o", out])
    yield ("PNG file of 1 GiB + 1 (sparse)", ["render", "torus", "--texture",
                                              str(d / "huge.png"), "--size", "64", "-o", out])
    yield ("FIFO as a texture", ["render", "torus", "--texture", str(d / "fifo.png"), "-o", out])
    yield ("/dev/zero as a volume", ["render", "carve", "--volume", "/dev/zero", "-o", out])
    yield ("volume 4096^3 (sparse, 192 GiB)", ["render", "carve", "--volume",
                                               str(d / "v4096.rgb"), "-o", out])
    yield ("volume 1024^3 with WGPU_TEX_MAX_VOXELS=2^27", ["render", "carve", "--volume",
                                                           str(d / "v1024.rgb"), "-o", out],
           {"WGPU_TEX_MAX_VOXELS": str(1 << 27)})
    yield ("make-volume 1024^3 (generation limit)", ["make-volume", "--size", "1024", "1024",
                                                     "1024", "-o", str(d / "m.rgb")])
    yield ("output is a directory (before the render)", ["render", "carve", "-o",
                                                         str(d / "dir.png")])
    yield ("--zoom 1e-30", ["render", "carve", "--zoom", "1e-30", "-o", out])
    if render:
        yield ("accepted: PPM 64x64 in an 8 GiB sparse file", ["render", "torus", "--texture",
                                                               str(d / "sparse.ppm"), "--size",
                                                               "64", "-o", out])
        for n in (128, 256, 512):
            vol = d / f"v{n}.rgb"
            subprocess.run([sys.executable, "-m", "wgpu_tex", "make-volume", "--size", str(n),
                            str(n), str(n), "-o", str(vol)], check=True, capture_output=True,
                           env=dict(os.environ, PYTHONPATH=str(ROOT)))
            yield (f"accepted: carve with a {n}^3 volume", ["render", "carve", "--volume",
                                                           str(vol), "--size", "64", "-o", out])


def section(rows, adapter: str) -> str:
    from wgpu_tex.io import limits
    lines = [SECTION, "",
             f"Measured by `bench/refusals.py` on {adapter}; each case a fresh "
             "`python -m wgpu_tex` process; peak RSS is the whole process's (Python, numpy, "
             "wgpu and the driver included). The limits (docs/conventions.md, *Limits*):", "",
             f"- images: at most {limits.DEFAULT_MAX_PIXELS:,} pixels (8192^2; Pillow's bomb "
             "limit is 89,478,485), checked from the header; `WGPU_TEX_MAX_PIXELS` or "
             f"`--max-pixels` changes it; image files over {limits.MAX_IMAGE_BYTES >> 20} MiB "
             "are refused unopened (a PNM is read only as far as its header says);",
             f"- volumes: each side at most {limits.MAX_VOLUME_SIDE}, at most min(1024^3, "
             f"available memory / {limits.BYTES_PER_VOXEL} B) voxels to load, available / "
             f"{limits.GENERATE_BYTES_PER_VOXEL} B to generate; `WGPU_TEX_MAX_VOXELS` "
             f"overrides; here now: {limits.max_voxels():,} to load, "
             f"{limits.max_voxels(limits.GENERATE_BYTES_PER_VOXEL):,} to generate;",
             "- only regular files are opened (FIFOs, devices refused without blocking).", "",
             "| case | status | seconds | peak RSS MiB | message |", "|---|---:|---:|---:|---|"]
    for name, r in rows:
        msg = (r["err"][0] if r["err"] else "").replace("|", "\\|")
        msg = msg if len(msg) < 140 else msg[:137] + "..."
        lines.append(f"| {name} | {r['rc']} | {r['s']:.2f} | {r['rss_mib']:.0f} | {msg} |")
    base = next((r["rss_mib"] for n, r in rows if n.startswith("accepted: PPM")), None)
    per = [(n.split()[-2], (r["rss_mib"] - base) * 2 ** 20 / int(n.split()[-2].split("^")[0]) ** 3)
           for n, r in rows if base and n.startswith("accepted: carve") and r["rc"] == 0]
    if per:
        lines += ["", "Peak memory of drawing a loaded volume, above the 64x64 torus render: "
                  + ", ".join(f"{b:.1f} B a voxel at {n}" for n, b in per)
                  + f" (the limit assumes {limits.BYTES_PER_VOXEL}). 1024^3 (about 12 GiB by "
                  "this measure) is inside the limit on a machine this size but was not run "
                  "here (a shared machine)."]
    return "\n".join(lines) + "\n"


def merge(report: Path, text: str) -> str:
    """``report`` with its Limits section replaced by ``text`` (appended if absent)."""
    old = report.read_text() if report.is_file() else ""
    head, _, tail = old.partition(SECTION)
    rest = tail.split("\n## ", 1)[1] if "\n## " in tail else ""
    return head.rstrip("\n") + "\n\n" + text + ("\n## " + rest if rest else "")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "bench" / "stress_report.md"))
    ap.add_argument("--no-render", action="store_true", help="only the refusals")
    a = ap.parse_args(argv)
    from wgpu_tex.io.atomic import write_text
    adapter = "(no GPU used)"
    if not a.no_render:
        from wgpu_tex.gpu.device import get_gpu
        adapter = get_gpu().summary()
    rows = []
    with tempfile.TemporaryDirectory(prefix="wgpu_tex_refusals_") as tmp:
        for case in cases(Path(tmp), not a.no_render):
            name, argv_, env = (case + ({},))[:3]
            r = run(argv_, env)
            rows.append((name, r))
            print(f"{name:<50} rc {r['rc']}  {r['s']:6.2f} s  {r['rss_mib']:7.0f} MiB  "
                  f"{(r['err'] or [''])[0][:90]}", flush=True)
    write_text(a.out, merge(Path(a.out), section(rows, adapter)))
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
