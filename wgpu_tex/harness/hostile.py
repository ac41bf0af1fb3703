"""The hostile-input corpus: commands and API calls made to hurt, each run in a fresh process.

Each :class:`Case` belongs to one class of defect the program must not have (data loss,
foreign code run from a cache, hangs, memory from tiny inputs, wrong output with status 0,
half-written sets of outputs, tracebacks, orphan processes, accepted nonsense, writes
outside a manifest's folder, an API laxer than the command line). A case makes its inputs
in a folder of its own, runs ``python -m wgpu_tex ...`` (or a snippet of API calls) there
with HOME and the cache folder inside it, and then checks, beyond its own condition:

- the exit status is one of those the case allows, all documented (never 70: a defect);
- a refusal says so in one line on stderr, with no traceback;
- the command ended within its timeout (no hang) and its peak RSS is under 1 GiB;
- no temporary of ours (``.wgpu_tex-*``) is left in the folder, and nothing was written
  outside it.

``wgpu-tex bench --stress`` runs the corpus and prints a table (``--markdown`` writes it);
``tests/test_hostile.py`` runs it in CI. Nothing here calls wgpu.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

RSS_LIMIT_MIB = 1024
NEVER = 70                       # the internal-error status: a defect, whatever the input
RUNNER = """
import json, os, resource, subprocess, sys, time
conf = json.loads(sys.argv[1])
if conf["fsize"]:       # a full disk: writes past this size fail (EFBIG; Python ignores SIGXFSZ)
    resource.setrlimit(resource.RLIMIT_FSIZE, (conf["fsize"], conf["fsize"]))
args = sys.argv[2:]
stdout = subprocess.PIPE
if conf["stdout"] == "full":
    stdout = open("/dev/full", "w")
elif conf["stdout"] == "closed":
    stdout, args = subprocess.DEVNULL, ["sh", "-c", 'exec "$@" >&-', "sh", *args]
t = time.perf_counter()
try:
    p = subprocess.run(args, stdout=stdout, stderr=subprocess.PIPE, text=True,
                       timeout=conf["timeout"])
    rc, err, out = p.returncode, p.stderr, p.stdout or ""
except subprocess.TimeoutExpired as e:
    rc, err, out = "timeout", (e.stderr or b"").decode(errors="replace"), ""
print(json.dumps({"rc": rc, "s": time.perf_counter() - t, "err": err, "out": out[-2000:],
                  "rss_mib": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024}))
"""


@dataclass(frozen=True)
class Case:
    """``argv``: the wgpu-tex arguments (or None and ``code``: Python run with the API);
    ``setup(folder)`` makes the inputs; ``expect``: the statuses allowed; ``check(folder,
    run)`` returns why the outcome is wrong, or None; ``stdout``: "pipe", "full"
    (/dev/full) or "closed"; ``env``: extra variables ({folder} is replaced); ``fsize``:
    the largest file the command may write (RLIMIT_FSIZE: a disk that fills up)."""

    name: str
    cls: str
    argv: tuple | None = None
    code: str = ""
    setup: Callable[[Path], None] | None = None
    expect: tuple = (2,)
    check: Callable[[Path, dict], str | None] | None = None
    timeout: float = 60.0
    stdout: str = "pipe"
    env: dict = field(default_factory=dict)
    fsize: int = 0                    # > 0: files larger than this cannot be written


@dataclass
class Outcome:
    case: Case
    rc: object
    seconds: float
    rss_mib: float
    message: str
    problems: list

    @property
    def ok(self) -> bool:
        return not self.problems


# ------------------------------------------------------------------------------ inputs
def _write(folder: Path, name: str, data) -> Path:
    path = folder / name
    path.parent.mkdir(parents=True, exist_ok=True)
    (path.write_bytes if isinstance(data, bytes) else path.write_text)(data)
    return path


def _png_header(width: int, height: int) -> bytes:
    """A small PNG claiming ``width`` x ``height`` (its rows compress to almost nothing)."""
    import struct
    import zlib

    def chunk(tag, data):
        return (struct.pack(">I", len(data)) + tag + data
                + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF))
    comp = zlib.compressobj(9)
    row = bytes(1 + 3 * width)
    body = b"".join(comp.compress(row) for _ in range(min(height, 2000))) + comp.flush()
    return (b"\x89PNG\r\n\x1a\n"
            + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", body) + chunk(b"IEND", b""))


def _users_files(folder: Path) -> None:
    for name in (".thesis.tmp.docx", ".notes.probe", ".x.tmp.1", "keep.txt"):
        _write(folder / "out", name, "the user's own file\n")


def _users_files_kept(folder: Path, run: dict) -> str | None:
    gone = [n for n in (".thesis.tmp.docx", ".notes.probe", ".x.tmp.1", "keep.txt")
            if not (folder / "out" / n).exists()]
    return f"deleted the user's {', '.join(gone)}" if gone else None


def _skipped_batch(folder: Path) -> None:
    _users_files(folder)
    _write(folder, "out/a.png", b"not rendered again")      # every job is skipped


def _planted_pickle(folder: Path) -> None:
    """A warm cache whose every entry is replaced by a pickle that writes a marker."""
    env = _env(folder, {})
    subprocess.run([sys.executable, "-m", "wgpu_tex", "info"], env=env, cwd=folder,
                   capture_output=True, timeout=120)
    import pickle

    class Plant:
        def __reduce__(self):
            return (os.system, (f"touch {folder / 'PWNED'}",))
    data = pickle.dumps(Plant())
    for entry in (folder / "cache" / "wgpu_tex" / "cparse").glob("*"):
        if entry.suffix in (".declarations", ".types", ".pickle"):
            entry.write_bytes(data)


def _no_marker(folder: Path, run: dict) -> str | None:
    return "the planted pickle ran" if (folder / "PWNED").exists() else None


def _fifo_cache(folder: Path) -> None:
    env = _env(folder, {})
    subprocess.run([sys.executable, "-m", "wgpu_tex", "info"], env=env, cwd=folder,
                   capture_output=True, timeout=120)
    for entry in (folder / "cache" / "wgpu_tex" / "cparse").glob("*"):
        entry.unlink()
        os.mkfifo(entry)


def _unchanged(name: str, data: bytes) -> Callable[[Path, dict], str | None]:
    def check(folder: Path, run: dict) -> str | None:
        path = folder / name
        if path.is_symlink() or not path.is_file() or path.read_bytes() != data:
            return f"{name} was changed"
        return None
    return check


# batch --jobs 2 over many jobs; SIGKILL the parent once its workers run; none may remain
KILL_BATCH = """
import os, signal, subprocess, sys, time
rows = "technique,output,size\\n" + "".join(f"torus,o/{i}.png,48\\n" for i in range(150))
open("m.csv", "w").write(rows)
p = subprocess.Popen([sys.executable, "-m", "wgpu_tex", "batch", "m.csv", "--jobs", "2"],
                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
def children(pid):
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                fields = open(f"/proc/{d}/stat").read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(d))
    return out
t = time.time()
while time.time() - t < 60 and not (os.path.isdir("o") and os.listdir("o")):
    time.sleep(0.2)
workers = children(p.pid)
if not workers:
    sys.exit("no worker process appeared")
os.kill(p.pid, signal.SIGKILL)
p.wait()
t = time.time()
alive = workers
while alive and time.time() - t < 20:
    time.sleep(0.2)
    alive = [w for w in alive if os.path.exists(f"/proc/{w}") and
             open(f"/proc/{w}/stat").read().rsplit(")", 1)[1].split()[0] != "Z"]
if alive:
    for w in alive:
        os.kill(w, signal.SIGKILL)
    sys.exit(f"{len(alive)} of {len(workers)} workers outlived their parent")
# the next run finishes the batch and removes the temporaries the killed one left
subprocess.run([sys.executable, "-m", "wgpu_tex", "batch", "m.csv", "-q"], check=True)
print(f"{len(workers)} workers, none left 20 s after the parent's SIGKILL")
"""


def _png_of(name: str, width: int, height: int) -> Callable[[Path, dict], str | None]:
    """``name`` is a whole PNG of ``width`` x ``height`` (its header and its last chunk)."""
    import struct

    def check(folder: Path, run: dict) -> str | None:
        path = folder / name
        if not path.is_file():
            return f"{name} was not written"
        with open(path, "rb") as f:
            head = f.read(24)
            f.seek(-12, os.SEEK_END)
            tail = f.read()
        if head[:8] != b"\x89PNG\r\n\x1a\n" or tail[4:8] != b"IEND":
            return f"{name} is not a whole PNG"
        if struct.unpack(">II", head[16:24]) != (width, height):
            return f"{name} is {struct.unpack('>II', head[16:24])}, not {(width, height)}"
        return None
    return check


def _manifest(rows: str, name: str = "jobs.csv") -> Callable[[Path], None]:
    return lambda folder: _write(folder, name, rows)


def _absent(*names: str) -> Callable[[Path, dict], str | None]:
    def check(folder: Path, run: dict) -> str | None:
        made = [n for n in names if (folder / n).exists()]
        return f"wrote {', '.join(made)}" if made else None
    return check


def _says(fragment: str) -> Callable[[Path, dict], str | None]:
    def check(folder: Path, run: dict) -> str | None:
        return None if fragment in run["err"] else f"the message does not say {fragment!r}"
    return check


def _api(body: str) -> str:
    """Each line of ``body`` is one API call that must raise BadInputError (or ValueError
    / TypeError naming the argument); the snippet exits 0 when every one did."""
    calls = [ln.strip() for ln in body.strip().splitlines() if ln.strip()]
    return "\n".join([
        "import math, sys",
        "import wgpu_tex",
        "from wgpu_tex.errors import BadInputError",
        "nan = math.nan",
        "failed = []",
        f"for call in {calls!r}:",
        "    try:",
        "        eval(call)",
        "    except (BadInputError, ValueError, TypeError) as e:",
        "        print(call, '->', str(e).splitlines()[0])",
        "    else:",
        "        failed.append(call)",
        "if failed:",
        "    print('accepted:', *failed, sep='\\n  ', file=sys.stderr)",
        "    sys.exit(1)",
        ""])


# ------------------------------------------------------------------------------ the corpus
def cases() -> list[Case]:
    R = ("render", "carve", "--size", "32")
    big_csv_field = "technique,model,output\ncarve,builtin:knot," + "x" * 200_000 + ".png\n"
    nested = "[" * 100_000 + "]" * 100_000
    return [
        # data loss
        Case("batch keeps the user's hidden files", "temporaries",
             ("batch", "jobs.csv"), setup=lambda f: (_skipped_batch(f), _write(
                 f, "jobs.csv", "technique,output\ncarve,out/a.png\n")),
             expect=(0,), check=_users_files_kept),
        Case("batch --force keeps the user's hidden files", "temporaries",
             ("batch", "jobs.csv", "--force", "--set", "size=16"),
             setup=lambda f: (_users_files(f), _write(
                 f, "jobs.csv", "technique,output\ncarve,out/a.png\n")),
             expect=(0,), check=_users_files_kept),
        # foreign code, hangs from the caches
        Case("a planted pickle in the parse cache is not run", "caches", ("info",),
             setup=_planted_pickle, expect=(0,), check=_no_marker, timeout=120),
        Case("a FIFO in the parse cache does not block", "caches", ("info",),
             setup=_fifo_cache, expect=(0,), timeout=60),
        # bounds before work
        Case("--views 1e9", "bounds", ("batch", "carve", "--views", "1000000000",
                                       "-o", "v{view}.png"), check=_says("--views")),
        Case("--set views=1e9", "bounds", ("batch", "carve", "--set", "views=1000000000",
                                           "-o", "v{view}.png"), check=_absent("v0.png")),
        Case("--views sphere:1e9", "bounds", ("batch", "carve", "--views", "sphere:1000000000",
                                              "-o", "v{view}.png"), check=_absent("v0.png")),
        Case("manifest views 1e9", "bounds", ("batch", "jobs.csv"),
             setup=_manifest("technique,views,output\ncarve,1000000000,v{view}.png\n"),
             expect=(1, 2)),
        Case("turntable --frames 1e9", "bounds",
             ("turntable", "carve", "--frames", "1000000000", "-o", "t.gif"),
             check=_says("--frames")),
        Case("output template {view:1000000000}", "bounds", ("batch", "jobs.csv"),
             setup=_manifest("technique,views,output\ncarve,2,{view:1000000000}.png\n"),
             expect=(1, 2)),
        Case("output template {row:>99999999999}", "bounds", ("batch", "jobs.csv"),
             setup=_manifest("technique,output\ncarve,{row:>99999999999}.png\n"),
             expect=(1, 2)),
        Case("output template {__class__}", "bounds", ("batch", "jobs.csv"),
             setup=_manifest("technique,output\ncarve,{row.__class__}.png\n"), expect=(1, 2)),
        Case("--jobs 0", "accepted nonsense", ("batch", "carve", "--jobs", "0", "-o", "j.png")),
        Case("--jobs -1", "accepted nonsense", ("batch", "carve", "--jobs", "-1", "-o", "j.png")),
        # memory from tiny inputs
        Case("--size 16384 --msaa 1 (drawn in tiles, under the memory budget)", "memory",
             ("render", "carve", "--size", "16384", "--msaa", "1", "-o", "big.png"),
             expect=(0,), check=_png_of("big.png", 16384, 16384), timeout=300),
        Case("--size 100000 (over the largest side drawn in tiles)", "memory",
             ("render", "carve", "--size", "100000", "-o", "huge.png"),
             check=lambda f, run: _absent("huge.png")(f, run) or _says("65536")(f, run),
             timeout=60),
        Case("a 20000^2 PNG of 100 kB", "memory",
             ("render", "torus", "--texture", "bomb.png", "--size", "32", "-o", "o.png"),
             setup=lambda f: _write(f, "bomb.png", _png_header(20000, 20000)),
             check=_absent("o.png")),
        Case("make-volume 1024^3", "memory",
             ("make-volume", "--size", "1024", "1024", "1024", "-o", "v.rgb"),
             check=_absent("v.rgb"), timeout=120),
        Case("--volume-size 1024^3", "memory",
             (*R, "--volume-size", "1024", "1024", "1024", "-o", "o.png"),
             expect=(2, 3, 4), check=_absent("o.png"), timeout=120),
        # wrong output with status 0
        Case("--depth and -o name one file", "outputs", (*R, "--depth", "o.png", "-o", "o.png"),
             check=_absent("o.png")),
        Case("--normals and --coverage name one file", "outputs",
             (*R, "--normals", "n.png", "--coverage", "n.png", "-o", "o.png"),
             check=_absent("o.png", "n.png")),
        Case("--ids and -o name one file", "outputs", (*R, "--ids", "o.png", "-o", "o.png"),
             check=_absent("o.png")),
        Case("--views random with a bad seed", "bounds",
             ("batch", "carve", "--views", "random:4:seed=abc", "-o", "v{view}.png"),
             check=_absent("v0.png")),
        Case("--views random with an inverted distance range", "bounds",
             ("batch", "carve", "--views", "random:4:distance=5..1", "-o", "v{view}.png"),
             check=_absent("v0.png")),
        Case("--transparent into JPEG", "outputs", (*R, "--transparent", "-o", "x.jpg"),
             check=_absent("x.jpg")),
        Case("--transparent into PPM", "outputs", (*R, "--transparent", "-o", "x.ppm"),
             check=_absent("x.ppm")),
        Case("--depth sidecar cannot be written", "outputs",
             (*R, "--depth", "d.png", "-o", "o.png"),
             setup=lambda f: (f / "d.png.json").mkdir(), expect=(1, 2),
             check=_absent("o.png", "d.png")),
        # tracebacks instead of one line
        Case("--distance=1e28", "one-line errors", (*R, "--distance=1e28", "-o", "o.png"),
             check=_absent("o.png")),
        Case("--distance=1e-30 (an eye inside the model)", "one-line errors",
             (*R, "--distance=1e-30", "-o", "o.png"), expect=(0, 2)),
        Case("--zoom=1e300", "one-line errors", (*R, "--zoom=1e300", "-o", "o.png"),
             expect=(0, 2)),
        Case("deeply nested JSON manifest", "one-line errors", ("batch", "jobs.json"),
             setup=_manifest(nested, "jobs.json"), expect=(1, 2, 65)),
        Case("CSV field over 131072 characters", "one-line errors", ("batch", "jobs.csv"),
             setup=_manifest(big_csv_field), expect=(1, 2, 65)),
        Case("non-UTF-8 manifest", "one-line errors", ("batch", "jobs.csv"),
             setup=lambda f: _write(f, "jobs.csv", b"technique,output\ncarve,\xff\xfe.png\n"),
             expect=(1, 2, 65)),
        Case("--explain > /dev/full", "one-line errors", (*R, "--explain", "-o", "o.png"),
             stdout="full", expect=(1, 2, 141)),
        Case("--explain with stdout closed", "one-line errors",
             (*R, "--explain", "-o", "o.png"), stdout="closed", expect=(1, 2, 141)),
        Case("dask at a closed port", "one-line errors",
             ("batch", "carve", "--executor", "dask", "--address", "tcp://127.0.0.1:1",
              "-o", "d.png"), expect=(1, 2, 3), timeout=60),
        # manifests write anywhere
        Case("manifest output ../x.png", "manifest paths", ("batch", "m/jobs.csv"),
             setup=_manifest("technique,output\ncarve,../x.png\n", "m/jobs.csv"),
             expect=(1, 2), check=_absent("x.png")),
        Case("manifest output /abs/x.png", "manifest paths", ("batch", "m/jobs.csv"),
             setup=lambda f: _write(f, "m/jobs.csv",
                                    f"technique,output\ncarve,{f / 'elsewhere' / 'x.png'}\n"),
             expect=(1, 2), check=_absent("elsewhere/x.png")),
        Case("manifest output ~/x.png", "manifest paths", ("batch", "m/jobs.csv"),
             setup=_manifest("technique,output\ncarve,~/x.png\n", "m/jobs.csv"),
             expect=(1, 2), check=_absent("home/x.png")),
        Case("manifest depth ../d.png", "manifest paths", ("batch", "m/jobs.csv"),
             setup=_manifest("technique,output,depth\ncarve,a.png,../d.png\n", "m/jobs.csv"),
             expect=(1, 2), check=_absent("d.png", "m/a.png")),
        # a disk that fills up: the old file stays, no temporary is left
        Case("full disk: render keeps the old image", "outputs",
             ("render", "carve", "--size", "256", "-o", "o.png"), fsize=4096,
             setup=lambda f: _write(f, "o.png", b"the old image"), expect=(1, 2),
             check=_unchanged("o.png", b"the old image")),
        Case("full disk: turntable GIF", "outputs",
             ("turntable", "carve", "--size", "64", "--frames", "6", "-o", "t.gif"),
             fsize=4096, expect=(1, 2), check=_absent("t.gif")),
        Case("full disk: batch keeps going, then fails", "outputs",
             ("batch", "carve", "--views", "2", "--set", "size=256", "-o", "b{view}.png"),
             fsize=4096, expect=(1, 2), check=_absent("b0.png", "b1.png")),
        Case("symlinked outputs naming one file", "outputs",
             (*R, "-o", "a.png", "--depth", "b.png"),
             setup=lambda f: (_write(f, "a.png", b"old"), os.symlink("a.png", f / "b.png")),
             check=_unchanged("a.png", b"old")),
        Case("a texture flag of another technique warns", "outputs",
             (*R, "--texture", "nosuch.png", "-o", "o.png"), expect=(0,),
             check=_says("--texture has no effect with carve")),
        # inputs
        Case("a PLY header claiming 10^9 faces", "memory", (*R, "--model", "m.ply", "-o", "o.png"),
             setup=lambda f: _write(f, "m.ply", b"ply\nformat binary_little_endian 1.0\n"
                                    b"element vertex 3\nproperty float x\nproperty float y\n"
                                    b"property float z\nelement face 1000000000\n"
                                    b"property list uchar int vertex_indices\nend_header\n"
                                    + bytes(36) + bytes(13)),
             expect=(2, 65), check=_absent("o.png")),
        Case("a FIFO as the model", "hangs", (*R, "--model", "m.obj", "-o", "o.png"),
             setup=lambda f: os.mkfifo(f / "m.obj"), expect=(66,), timeout=30),
        Case("a FIFO as the manifest", "hangs", ("batch", "m.csv"),
             setup=lambda f: os.mkfifo(f / "m.csv"), expect=(2, 66), timeout=30),
        Case("--max-memory 1", "bounds", ("--max-memory", "1", *R, "-o", "o.png"),
             check=_absent("o.png")),
        Case("a job asking --size 100000", "bounds",
             ("batch", "carve", "--set", "size=100000", "-o", "b.png"), expect=(1,),
             check=_says("65536")),
        # process hygiene
        Case("kill -9 of batch --jobs 2 leaves no worker", "processes", code=KILL_BATCH,
             expect=(0,), timeout=120),
        Case("manifest output through a symlink out of its folder", "manifest paths",
             ("batch", "m/jobs.csv"),
             setup=lambda f: (_write(f, "m/jobs.csv", "technique,output,size\ncarve,out/x.png,16\n"),
                              (f / "elsewhere").mkdir(), os.symlink(f / "elsewhere", f / "m" / "out")),
             expect=(2,), check=_absent("elsewhere/x.png")),
        Case("export-html over its size limit", "memory",
             ("export-html", "carve", "--max-page-mb", "0.5", "-o", "e.html"),
             check=_absent("e.html")),
        Case("export-html with an extra output", "outputs",
             ("export-html", "carve", "--depth", "d.npy", "-o", "e.html"),
             check=_absent("e.html", "d.npy")),
        Case("--tile-size into JPEG", "outputs",
             ("render", "carve", "--size", "128", "--tile-size", "64", "-o", "t.jpg"),
             check=_absent("t.jpg")),
        # the API validates like the command line
        Case("the API refuses what the command line refuses", "api", code=_api("""
            wgpu_tex.render("carve", rotate=(nan, 0, 0), size=16)
            wgpu_tex.render("carve", bogus=1, size=16)
            wgpu_tex.render("carve", light="bright", size=16)
            wgpu_tex.render("carve", size=True)
            wgpu_tex.render("carve", size=(16, -16))
            wgpu_tex.render("carve", camera=dict(distance=1e28), size=16)
            wgpu_tex.render("carve", camera=dict(view=(0, nan)), size=16)
            wgpu_tex.render("carve", msaa=3, size=16)
            wgpu_tex.render("carve", size=10**9)
            wgpu_tex.make_object("carve", volume_size=(10**6, 10**6, 10**6))
            wgpu_tex.make_scene([1, 2])
            wgpu_tex.render("nosuch", size=16)
            wgpu_tex.render("carve", rotate="abc", size=16)
            wgpu_tex.render("carve", size=16, cuts=[(1, 2)])
            wgpu_tex.render("uv", model="nosuch.obj", size=16)
            wgpu_tex.render("carve", size=16, quality="bogus")
            wgpu_tex.export_html("e.html", "carve", size=16, bogus=1)
            wgpu_tex.export_html("e.txt", "carve", size=16)
            """), expect=(0,), timeout=120),
    ]


# ------------------------------------------------------------------------------ running
def _env(folder: Path, extra: dict) -> dict:
    root = Path(__file__).resolve().parents[2]
    env = dict(os.environ, HOME=str(folder / "home"), XDG_CACHE_HOME=str(folder / "cache"),
               PYTHONPATH=os.pathsep.join(filter(None, [str(root),
                                                        os.environ.get("PYTHONPATH")])))
    env.pop("WGPU_TEX_MAX_MEMORY", None)
    env.update({k: v.format(folder=folder) for k, v in extra.items()})
    return env


def _snapshot(folder: Path) -> set:
    return {p.relative_to(folder) for p in folder.rglob("*")
            if "cache" not in p.relative_to(folder).parts[:1]}


def run_case(case: Case, root: Path) -> Outcome:
    folder = root / "".join(c if c.isalnum() else "_" for c in case.name)[:60]
    (folder / "home").mkdir(parents=True)
    if case.setup:
        case.setup(folder)
    before = _snapshot(folder)
    outside = {p.name for p in root.parent.iterdir()} if root.parent != root else set()
    if case.argv is not None:
        cmd = [sys.executable, "-m", "wgpu_tex", *case.argv]
    else:
        cmd = [sys.executable, "-c", case.code]
    conf = {"stdout": case.stdout, "timeout": case.timeout, "fsize": case.fsize}
    wrapped = [sys.executable, "-c", RUNNER, json.dumps(conf), *cmd]
    p = subprocess.run(wrapped, capture_output=True, text=True, cwd=folder,
                       env=_env(folder, case.env), timeout=case.timeout + 60)
    run = json.loads(p.stdout)
    problems = []
    rc = run["rc"]
    if rc == "timeout":
        problems.append(f"still running after {case.timeout:.0f} s")
    elif rc == NEVER:
        problems.append("internal error (status 70)")
    elif rc not in case.expect:
        problems.append(f"status {rc}, expected {' or '.join(map(str, case.expect))}")
    err = run["err"]
    if "Traceback" in err:
        problems.append("a traceback on stderr")
    if rc not in (0, "timeout") and case.argv is not None:
        lines = [ln for ln in err.splitlines() if ln.startswith("wgpu-tex")]
        if not lines:
            problems.append("no one-line 'wgpu-tex: ...' message on stderr")
    if run["rss_mib"] > RSS_LIMIT_MIB:
        problems.append(f"peak RSS {run['rss_mib']:.0f} MiB > {RSS_LIMIT_MIB} MiB")
    made = _snapshot(folder) - before
    temps = sorted(str(p) for p in made if p.name.startswith(".wgpu_tex-"))
    if temps:
        problems.append(f"temporaries left: {', '.join(temps[:3])}")
    if root.parent != root:
        new_outside = {p.name for p in root.parent.iterdir()} - outside - {root.name}
        if new_outside:
            problems.append(f"wrote outside its folder: {', '.join(sorted(new_outside))}")
    if case.check and rc != "timeout":
        why = case.check(folder, run)
        if why:
            problems.append(why)
    message = next((ln for ln in reversed(err.strip().splitlines()) if ln.strip()), "")
    return Outcome(case, rc, run["s"], run["rss_mib"], message, problems)


def run_all(names=None, progress=None) -> list[Outcome]:
    """Every case (or those whose name contains one of ``names``), each in a new folder
    inside a private temporary folder of its own."""
    out = []
    with tempfile.TemporaryDirectory(prefix="wgpu_tex-hostile-") as top:
        root = Path(top) / "cases"
        root.mkdir()
        for case in cases():
            if names and not any(n in case.name for n in names):
                continue
            res = run_case(case, root)
            out.append(res)
            if progress:
                progress(res)
    return out


def table(results: list[Outcome]) -> str:
    lines = ["| class | case | status | s | peak RSS MiB | result |", "|---|---|---:|---:|---:|---|"]
    for r in results:
        verdict = "ok" if r.ok else "**" + "; ".join(r.problems) + "**"
        lines.append(f"| {r.case.cls} | {r.case.name} | {r.rc} | {r.seconds:.1f} | "
                     f"{r.rss_mib:.0f} | {verdict} |")
    bad = sum(not r.ok for r in results)
    lines.append("")
    lines.append(f"{len(results)} cases, {len(results) - bad} held, {bad} failed.")
    return "\n".join(lines)


def cmd_stress(args) -> int:
    """``wgpu-tex bench --stress``: run the corpus, print the table, 1 if any case failed."""
    t0 = time.perf_counter()

    def progress(res: Outcome):
        if not getattr(args, "quiet", False):
            flag = "ok " if res.ok else "BAD"
            print(f"  {flag} {res.case.cls:<18} {res.case.name:<48} {res.seconds:5.1f} s "
                  f"{res.rss_mib:5.0f} MiB  {res.message[:70] if res.ok else res.problems}",
                  file=sys.stderr, flush=True)
    results = run_all(progress=progress)
    text = table(results) + f"\n\nRun in {time.perf_counter() - t0:.0f} s.\n"
    print(text)
    if getattr(args, "markdown", None):
        from wgpu_tex.io.atomic import write_text
        write_text(args.markdown, "# Hostile inputs\n\n" + text)
        print(f"wrote {args.markdown}")
    if not all(r.ok for r in results):
        raise SystemExit(1)
    return 0
