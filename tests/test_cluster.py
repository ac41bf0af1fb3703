"""The dask executor on a two-worker LocalCluster (issue 33): a long batch streams (at
most K futures at once, worker memory flat), images equal local renders, workers in
another folder read the driver's relative paths, a file a worker cannot see is named
with the worker, workers create no folders, extra outputs come back to the driver;
adapters by index (``WGPU_TEX_ADAPTER=index:N``, ``--adapter``) and ``--resources``."""
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from wgpu_tex.apps import batch as B
from wgpu_tex.errors import BadInputError, GPUError
from wgpu_tex.gpu.device import choose_adapter
from wgpu_tex.io import load_image

pytestmark = pytest.mark.gpu

LONG_JOBS = int(os.environ.get("WGPU_TEX_CLUSTER_JOBS", "2000"))
SAMPLE_EVERY = 100
WARMUP_SAMPLES = 3          # samples taken before the memory is judged
FLAT_MB = 20                # a worker's RSS may move this much after the warm-up
TINY = ["--size", "16", "--msaa", "1"]
# the long batch's jobs: small, but each result (48x48 image and --float array, ~45 KiB)
# large enough that results a worker kept would show in its RSS (~75 MB over 2000 jobs)
LONG = ["--size", "48", "--msaa", "1"]


def _rss():
    import psutil
    return psutil.Process().memory_info().rss


def _held(dask_worker):
    return len(dask_worker.data)


def _tasks(dask_scheduler):
    return len(dask_scheduler.tasks)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """(client, other): a LocalCluster of two worker processes, one thread each, whose
    workers run in the folder ``other`` (not the driver's)."""
    distributed = pytest.importorskip("distributed")
    other = tmp_path_factory.mktemp("other")
    cl = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None)
    client = distributed.Client(cl)
    client.run(os.chdir, str(other))
    assert set(client.run(os.getcwd).values()) == {str(other)}
    try:
        yield client, other
    finally:
        client.close()
        cl.close()


@pytest.fixture
def here(tmp_path, monkeypatch):
    """The driver's folder, with a mesh file ``torus.ply``."""
    from wgpu_tex.api import _mesh
    from wgpu_tex.io.meshes import save_mesh
    save_mesh(tmp_path / "torus.ply", _mesh("builtin:knot"))
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _local_image(here, argv, name):
    """The image the local executor (this process) renders for ``argv``."""
    out = f"local/{name}"
    (res,) = B.batch([[*argv, "-o", out]], "local", force=True)
    assert res.status == "ok", res.error
    return load_image(here / out)


def _tree(folder):
    return sorted(str(p.relative_to(folder)) for p in Path(folder).rglob("*"))


# -- 1. streaming: a long batch with flat worker memory and at most K futures ----------
def test_long_batch_streams_with_flat_worker_memory(cluster, here, monkeypatch):
    import distributed
    client, other = cluster
    before_other = _tree(other)
    live, peak = [0], [0]
    submit, release = distributed.Client.submit, distributed.Future.release

    def counted_submit(self, *a, **k):
        fut = submit(self, *a, **k)
        live[0] += 1
        peak[0] = max(peak[0], live[0])
        return fut

    def counted_release(self, *a, **k):
        if not getattr(self, "_counted_release", False):
            self._counted_release = True
            live[0] -= 1
        return release(self, *a, **k)
    monkeypatch.setattr(distributed.Client, "submit", counted_submit)
    monkeypatch.setattr(distributed.Future, "release", counted_release)

    jobs = [["carve", "--model", "torus.ply", *LONG, "--rotate", f"0,{i * 0.18:.2f},0",
             "--float", f"float/{i:04d}.npy", "-o", f"out/{i:04d}.png"]
            for i in range(LONG_JOBS)]
    k = B.IN_FLIGHT_PER_THREAD * 2              # two workers, one thread each
    rss, held, tasks, ok = [], [], [], 0
    t0 = time.perf_counter()
    for n, res in enumerate(B.batch(jobs, "dask", address=client.scheduler.address), 1):
        assert res.status == "ok", (res.where, res.error)
        assert res.worker.startswith("tcp://127.0.0.1:"), res.worker
        ok += 1
        if n % SAMPLE_EVERY == 0:
            rss.append(client.run(_rss))
            held.append(max(client.run(_held).values()))
            tasks.append(client.run_on_scheduler(_tasks))
    seconds = time.perf_counter() - t0
    print(f"\n{LONG_JOBS} jobs in {seconds:.1f} s; futures at most {peak[0]} (K={k}); "
          f"results held by a worker at most {max(held)}; scheduler tasks at most "
          f"{max(tasks)}")
    for addr in sorted(rss[0]):
        print(addr, "RSS MB:", " ".join(f"{s[addr] / 2**20:.1f}" for s in rss))
    assert ok == LONG_JOBS and len(os.listdir(here / "out")) == LONG_JOBS
    assert len(os.listdir(here / "float")) == LONG_JOBS
    assert 1 <= peak[0] <= k, f"the driver held {peak[0]} futures at once (K={k})"
    assert live[0] == 0, f"{live[0]} futures never released"
    assert max(held) <= k and max(tasks) <= k + 2, (held, tasks)
    for addr in rss[0]:                     # flat after the warm-up
        series = [s[addr] / 2**20 for s in rss if addr in s]
        base = float(np.median(series[WARMUP_SAMPLES - 1:WARMUP_SAMPLES + 2]))
        late = series[-5:]
        assert max(late) - base <= FLAT_MB, (addr, base, series)
    # workers in another folder read the driver's relative torus.ply, created nothing
    assert _tree(other) == before_other
    for i in (0, LONG_JOBS // 2, LONG_JOBS - 1):       # the same image as a local render
        local = _local_image(here, jobs[i][:-4], f"{i}.png")
        assert np.array_equal(load_image(here / "out" / f"{i:04d}.png"), local), i


# -- 2. paths, missing files, folders --------------------------------------------------
def test_worker_in_other_folder_reads_relative_model(cluster, here):
    client, other = cluster
    argv = ["carve", "--model", "torus.ply", *TINY, "--rotate", "20,30,0"]
    assert not (other / "torus.ply").exists()
    (res,) = B.batch([[*argv, "-o", "rel/x.png"]], "dask", address=client.scheduler.address)
    assert res.status == "ok", res.error
    assert np.array_equal(load_image(here / "rel" / "x.png"), _local_image(here, argv, "x.png"))


def test_missing_file_names_worker_and_path(cluster, here):
    client, other = cluster
    workers = set(client.nthreads())
    (res,) = B.batch([["carve", "--model", "gone.ply", *TINY, "-o", "m/x.png"]], "dask",
                     address=client.scheduler.address)
    assert res.status == "failed"
    assert str(here / "gone.ply") in res.error, res.error
    assert any(f"worker {w} (" in res.error for w in workers), (res.error, workers)
    assert "no such file" in res.error


def test_workers_create_no_folder_and_send_every_output(cluster, here):
    client, other = cluster
    before_other = _tree(other)
    argv = ["carve", "--model", "torus.ply", *TINY, "--rotate", "0,40,0"]
    extras = ["--depth", "deep/a/d.npy", "--normals", "deep/b/n.png",
              "--coverage", "deep/c/c.png", "--float", "deep/f.npy", "--ids", "deep/i.png"]
    (res,) = B.batch([[*argv, *extras, "-o", "deep/img/x.png"]], "dask",
                     address=client.scheduler.address)
    assert res.status == "ok", res.error
    assert _tree(other) == before_other, "a worker created something in its own folder"
    got = _tree(here / "deep")
    for name in ("a/d.npy", "b/n.png", "c/c.png", "f.npy", "i.png", "img/x.png"):
        assert name in got, got
    # the same files a local render writes
    (loc,) = B.batch([[*argv, "--depth", "ld.npy", "--normals", "ln.png", "--coverage",
                       "lc.png", "--float", "lf.npy", "--ids", "li.png", "-o", "lx.png"]],
                     "local", force=True)
    assert loc.status == "ok", loc.error
    assert np.array_equal(np.load(here / "deep/a/d.npy"), np.load(here / "ld.npy"))
    assert np.array_equal(np.load(here / "deep/f.npy"), np.load(here / "lf.npy"))
    assert np.array_equal(load_image(here / "deep/b/n.png"), load_image(here / "ln.png"))
    assert np.array_equal(load_image(here / "deep/c/c.png"), load_image(here / "lc.png"))
    assert np.array_equal(load_image(here / "deep/img/x.png"), load_image(here / "lx.png"))
    import imageio.v3 as iio                         # 16-bit: read as written
    ids = iio.imread(here / "deep/i.png")
    assert ids.dtype == np.uint16 and np.array_equal(ids, iio.imread(here / "li.png"))
    assert set(np.unique(ids)) == {0, 1}


# -- 3. resources: one renderer per GPU -------------------------------------------------
def test_resources_run_only_on_workers_that_offer_them(cluster, here, tmp_path_factory):
    client, other = cluster
    address = client.scheduler.address
    jobs = [["carve", "--model", "torus.ply", *TINY, "-o", f"gpu/{i}.png"] for i in range(4)]
    with pytest.raises(BadInputError, match="no worker .* offers --resources GPU=1"):
        list(B.batch(jobs, "dask", address=address, resources="GPU=1"))
    gpu_dir = tmp_path_factory.mktemp("gpu_worker")
    proc = subprocess.Popen([str(Path(sys.executable).with_name("dask")), "worker", address,
                             "--nthreads", "1", "--resources", "GPU=1", "--no-dashboard"],
                            cwd=gpu_dir, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.time() + 60
        while len(client.nthreads()) < 3:
            assert time.time() < deadline and proc.poll() is None, "dask worker did not start"
            time.sleep(0.2)
        info = client.scheduler_info(n_workers=-1)["workers"]
        gpu_worker = next(a for a, w in info.items() if w.get("resources", {}).get("GPU"))
        results = list(B.batch(jobs, "dask", address=address, resources={"GPU": 1}))
        assert [r.status for r in results] == ["ok"] * 4, [r.error for r in results]
        assert {r.worker.split()[0] for r in results} == {gpu_worker}
        assert _tree(gpu_dir) == [], "the worker created something in its folder"
    finally:
        proc.terminate()
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def test_resources_need_dask():
    with pytest.raises(BadInputError, match="--resources is for --executor dask"):
        list(B.batch([["carve", "-o", "x.png"]], "local", resources="GPU=1"))
    with pytest.raises(BadInputError, match="NAME=AMOUNT"):
        B.check_resources("GPU")
    assert B.check_resources("GPU=1,MEM=2") == {"GPU": 1.0, "MEM": 2.0}


# -- 4. adapters by index --------------------------------------------------------------
class Fake:
    def __init__(self, device, adapter_type="DiscreteGPU", backend="Vulkan"):
        self.info = {"device": device, "adapter_type": adapter_type, "backend_type": backend}


def test_index_tells_identical_adapters_apart():
    a, b, cpu = Fake("NVIDIA H100"), Fake("NVIDIA H100"), Fake("llvmpipe", "CPU")
    assert choose_adapter([cpu, a, b], "index:0") is cpu     # the index, not the ranking
    assert choose_adapter([cpu, a, b], "index:2") is b
    assert choose_adapter([cpu, a, b], " INDEX:1 ") is a
    with pytest.raises(GPUError) as err:
        choose_adapter([cpu, a, b], "index:99")
    text = str(err.value)
    assert "\n" not in text and "no adapter 99" in text and "there are 3" in text, text
    with pytest.raises(GPUError, match="whole number"):
        choose_adapter([a], "index:one")


PROBE = """
import json
from wgpu_tex.gpu import device
gpu = device.get_gpu()
first = device.list_adapters()[0].info
print(json.dumps([gpu.name, first.get("device"), gpu.backend, first.get("backend_type")]))
"""


def test_adapter_env_index_selects_and_refuses():
    env = {**os.environ, "WGPU_TEX_ADAPTER": "index:0"}
    res = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                         env=env, timeout=120)
    assert res.returncode == 0, res.stderr
    import json
    name, first, backend, first_backend = json.loads(res.stdout.strip().splitlines()[-1])
    assert (name, backend) == (first, first_backend)
    env["WGPU_TEX_ADAPTER"] = "index:99"
    res = subprocess.run([sys.executable, "-m", "wgpu_tex", "info"], capture_output=True,
                         text=True, env=env, timeout=120)
    assert res.returncode != 0
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "no adapter 99" in lines[0], res.stderr
    assert "there is 1" in lines[0] or "there are " in lines[0], lines[0]


def test_adapter_all_gives_worker_i_adapter_i_mod_count(monkeypatch):
    from wgpu_tex.gpu import device
    monkeypatch.setattr(device, "list_adapters", lambda: [Fake("x"), Fake("x"), Fake("y")])
    assert [B.adapter_env("all", i) for i in range(5)] == [
        "index:0", "index:1", "index:2", "index:0", "index:1"]
    assert B.adapter_env(1, 7) == "index:1" and B.adapter_env(None) is None
    with pytest.raises(BadInputError, match="--adapter takes N"):
        B.check_adapter("first")


def test_adapter_flag_reaches_local_workers(here):
    def run(*extra):
        return subprocess.run([sys.executable, "-m", "wgpu_tex", "batch", "--quiet", "carve",
                               "torus", "-o", "ad/{technique}.png", "--set", "size=16",
                               "--set", "msaa=1", "--jobs", "2", "--force", *extra],
                              cwd=here, capture_output=True, text=True, timeout=300)
    res = run("--adapter", "all")
    assert res.returncode == 0, res.stderr
    assert "2 rendered" in res.stdout
    res = run("--adapter", "7")                 # each worker gets index:7: no such adapter
    assert res.returncode == 1
    assert res.stderr.count("WGPU_TEX_ADAPTER='index:7': no adapter 7") == 2, res.stderr
