"""Tests for wgpu_tex.scene.procedural: marble (and its caches), brick tiling, the hills probe and
its equirect round trip, and the built-in meshes."""
from __future__ import annotations

import os

import numpy as np
import pytest

from wgpu_tex.scene import procedural as R
from wgpu_tex.errors import BadInputError


@pytest.fixture(autouse=True)
def isolated_cache(tmp_path, monkeypatch):
    """Every test gets its own on-disk cache folder and an empty in-memory cache."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    R._marble_cached.cache_clear()
    yield tmp_path / "xdg" / "wgpu_tex"
    R._marble_cached.cache_clear()


@pytest.fixture(scope="module")
def marble128():
    return R.generate_marble((128, 128, 128), 0)


# ----------------------------------------------------------------------------- marble


def test_marble_deterministic_and_seeded():
    a = R.marble_volume(32, seed=5)
    R._marble_cached.cache_clear()
    b = R.generate_marble((32, 32, 32), 5)
    c = R.generate_marble((32, 32, 32), 6)
    assert a.dtype == np.uint8 and a.shape == (32, 32, 32, 3)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a.astype(int) - c.astype(int)).mean() > 5.0


def test_marble_not_constant_and_varies_along_every_axis(marble128):
    lum = marble128.astype(np.float64).mean(axis=-1)
    assert lum.std() > 10.0
    assert 150 < lum.mean() < 245            # mostly light stone with darker veins
    assert lum.min() < 150 and lum.max() > 220
    shift = []
    for axis in (2, 1, 0):                    # x, y, z
        a = np.moveaxis(lum, axis, 0)
        shift.append(np.abs(a[8:] - a[:-8]).mean())
    # real variation along each axis, of comparable scale (not stretched along one)
    assert min(shift) > 10.0, shift
    assert max(shift) / min(shift) < 2.0, shift


def test_marble_colour_is_marble_like(marble128):
    v = marble128.reshape(-1, 3).astype(int)
    light = v[v.mean(1) > 200]
    assert len(light) > 0.5 * len(v)          # mostly light
    assert (light[:, 0] >= light[:, 2]).mean() > 0.9   # cream base (warm)
    dark = v[v.mean(1) < 150]
    assert len(dark) > 0.005 * len(v)
    assert (dark[:, 2] > dark[:, 0]).mean() > 0.9      # grey-blue veins


def test_marble_raw_layout():
    vol = R.marble_volume(128)
    assert vol.shape == (128, 128, 128, 3)
    assert len(vol.tobytes()) == 3 * 128 ** 3
    X, Y, Z = 20, 12, 8
    vol = R.marble_volume((X, Y, Z), seed=2)
    assert vol.shape == (Z, Y, X, 3)
    raw = vol.tobytes()
    rng = np.random.default_rng(0)
    for _ in range(50):
        i, j, k = rng.integers(X), rng.integers(Y), rng.integers(Z)
        off = 3 * (i + X * (j + Y * k))
        assert tuple(raw[off:off + 3]) == tuple(vol[k, j, i])


def test_marble_non_cubic_is_unstretched_crop():
    big = R.generate_marble((32, 32, 32), 1)
    crop = R.generate_marble((32, 16, 8), 1)
    np.testing.assert_array_equal(crop, big[:8, :16, :32])


def _cache_body(path):
    """The body of a cache file: after the magic line and the JSON header line."""
    return path.read_bytes().split(b"\n", 2)[2]


def test_marble_disk_cache_round_trip(isolated_cache):
    path = R.marble_cache_path(24, seed=3)
    assert path.parent == isolated_cache
    assert path.name == f"marble_24_3_v{R.MARBLE_VERSION}.rgb"
    vol = R.marble_volume(24, seed=3)
    assert _cache_body(path) == vol.tobytes()
    assert [p.name for p in isolated_cache.iterdir()] == [path.name]   # no temp files left
    # the next process (empty memory cache) reads the file: prove it by planting content
    planted = np.arange(vol.size, dtype=np.uint64).astype(np.uint8)
    R.write_cache(path, R.marble_cache_params((24, 24, 24), 3), planted.tobytes())
    R._marble_cached.cache_clear()
    np.testing.assert_array_equal(R.marble_volume(24, seed=3).reshape(-1), planted)
    assert R.marble_cache_path((4, 5, 6), 0).name == f"marble_4x5x6_0_v{R.MARBLE_VERSION}.rgb"


@pytest.mark.parametrize("junk", [b"", b"garbage", bytes(3 * 24 ** 3 + 1)])
def test_marble_corrupt_cache_regenerated(isolated_cache, junk):
    path = R.marble_cache_path(24, seed=4)
    path.parent.mkdir(parents=True)
    path.write_bytes(junk)
    vol = R.marble_volume(24, seed=4)
    np.testing.assert_array_equal(vol, R.generate_marble((24, 24, 24), 4))
    assert _cache_body(path) == vol.tobytes()


def test_marble_memory_cache_returns_independent_copies():
    a = R.marble_volume(16)
    a[:] = 0
    assert R.marble_volume(16).any()
    assert R._marble_cached.cache_info().hits >= 1


def test_marble_unwritable_cache_still_works(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    assert R.marble_volume(8).shape == (8, 8, 8, 3)


@pytest.mark.parametrize("size", [0, -3, (4, 4), (4, 4, 0), "big", 5000])
def test_marble_bad_size(size):
    with pytest.raises(BadInputError):
        R.marble_volume(size)


# ----------------------------------------------------------------------------- brick


def _wrap_stats(img: np.ndarray, axis: int, joints):
    """(wrap difference, interior differences at the same structural phase, all interior
    adjacent differences), as mean abs RGB differences of adjacent lines along ``axis``."""
    a = np.moveaxis(img.astype(np.float64), axis, 0)
    d = np.abs(np.diff(a, axis=0)).mean(axis=(1, 2))
    wrap = np.abs(a[-1] - a[0]).mean()
    return wrap, d[np.asarray(joints) - 1], d


def test_brick_shape_and_look():
    img = R.brick_texture(512, 256, seed=0, rows=4, cols=4)
    assert img.shape == (256, 512, 3) and img.dtype == np.uint8
    red = img[..., 0].astype(int) - img[..., 2]
    assert (red > 60).mean() > 0.6          # mostly brick red
    assert (np.abs(red) < 30).mean() > 0.05  # grey mortar lines


@pytest.mark.parametrize("w,h,rows,cols,seed", [(512, 256, 4, 4, 0), (300, 200, 6, 5, 7)])
def test_brick_tiles_seamlessly(w, h, rows, cols, seed):
    img = R.brick_texture(w, h, seed=seed, rows=rows, cols=cols)
    for axis, n, count in ((1, w, cols), (0, h, rows)):
        joints = [round(k * n / count) for k in range(1, count)]
        wrap, at_joints, all_d = _wrap_stats(img, axis, joints)
        # the border is a joint like the interior ones: no larger difference than they have
        assert wrap <= 1.25 * at_joints.max() + 1.0, (axis, wrap, at_joints)
        # and nothing like an edge: far below the brick/mortar transitions
        assert wrap < 0.5 * all_d.max(), (axis, wrap, all_d.max())
    tiled = np.tile(img, (2, 2, 1))
    assert np.array_equal(tiled[:h, w - 1], img[:, -1]) and np.array_equal(tiled[:h, w], img[:, 0])


def test_brick_wrap_check_detects_a_seam():
    """Control: a crop that breaks the period fails the same statistic by a wide margin."""
    img = R.brick_texture(512, 256)[:, :475]
    wrap, _, all_d = _wrap_stats(img, 1, [128, 256, 384])
    assert wrap > all_d.max()


def test_brick_deterministic_and_bad_rows():
    np.testing.assert_array_equal(R.brick_texture(seed=3), R.brick_texture(seed=3))
    assert not np.array_equal(R.brick_texture(seed=3), R.brick_texture(seed=4))
    with pytest.raises(BadInputError):
        R.brick_texture(rows=3)
    with pytest.raises(BadInputError):
        R.brick_texture(width=0)


def test_wood_texture():
    img = R.wood_texture(256, 128, seed=1)
    assert img.shape == (128, 256, 3) and img.dtype == np.uint8
    assert (img[..., 0] > img[..., 2]).all()     # brown
    assert img.astype(float).std() > 5


# ----------------------------------------------------------------------------- hills probe


def test_sphere_map_direction_unit_and_reflection():
    rng = np.random.default_rng(1)
    s, t = rng.uniform(0, 1, (2, 10000))
    d, inside = R.sphere_map_direction(s, t)
    assert d.shape == (10000, 3) and inside.shape == (10000,)
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1.0, atol=1e-12)
    x, y = 2 * s - 1, 2 * t - 1
    np.testing.assert_array_equal(inside, x * x + y * y <= 1)
    n = np.stack([x, y, np.sqrt(np.clip(1 - x * x - y * y, 0, None))], -1)[inside]
    u = np.array([0.0, 0.0, -1.0])
    # mirror law: the angle of incidence equals the angle of reflection, coplanar with n
    np.testing.assert_allclose((d[inside] * n).sum(-1), -(n @ u), atol=1e-12)
    np.testing.assert_allclose(np.cross(d[inside] + (-u), n), 0.0, atol=1e-12)
    np.testing.assert_allclose(R.sphere_map_direction(0.5, 0.5)[0], [0, 0, 1])
    dt, _ = R.sphere_map_direction(0.5, 0.5 + 0.5 / np.sqrt(2))   # 45 degrees up -> zenith
    np.testing.assert_allclose(dt, [0, 1, 0], atol=1e-12)


def test_sphere_map_rim_has_no_nan():
    ang = np.linspace(0, 2 * np.pi, 721)
    s, t = 0.5 + 0.5 * np.cos(ang), 0.5 + 0.5 * np.sin(ang)
    d, _ = R.sphere_map_direction(s, t)
    assert np.isfinite(d).all()
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1.0, atol=1e-9)
    d2, inside = R.sphere_map_direction([0.0, 1.0, 0.0, 2.0], [0.0, 0.5, 0.5, -1.0])
    assert np.isfinite(d2).all() and inside.tolist() == [False, True, True, False]
    assert np.isfinite(R.hills_environment(d)).all()


def test_hills_probe_layout_and_classification():
    size = 256
    img = R.hills_probe(size)
    assert img.shape == (size, size, 3) and img.dtype == np.uint8
    s, t = R.sphere_map_pixel_st(size)
    assert s[0, 0] == 0.5 / size and t[0, 0] == 1 - 0.5 / size     # row 0 = top
    d, inside = R.sphere_map_direction(s, t)
    assert not img[~inside].any()                                  # outside: black
    assert (img[inside].max(-1) > 0).all()
    rgb = img.astype(int)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    sky = inside & (d[..., 1] > 0.5)
    ground = inside & (d[..., 1] < -0.3)
    assert sky[: size // 2].sum() > 1000 and ground[size // 2:].sum() > 1000
    assert not sky[size // 2:].any() and not ground[: size // 2].any()  # sky up, ground down
    away_from_sun = d @ R.SUN_DIRECTION < np.cos(np.radians(10.0))
    assert (b[sky & away_from_sun] > r[sky & away_from_sun] + 40).all()
    assert (b[sky] >= r[sky]).mean() > 0.98
    assert (r[ground] > b[ground]).all() and (g[ground] > b[ground]).all()
    assert R.is_sky(d[sky]).all() and not R.is_sky(d[ground]).any()
    # the sun: the brightest spot, in the upper half, where SUN_DIRECTION reflects
    n = R.SUN_DIRECTION + [0, 0, 1]
    n /= np.linalg.norm(n)
    col, row = (n[0] + 1) / 2 * size, (1 - (n[1] + 1) / 2) * size
    tot = rgb.sum(-1)
    br, bc = np.argwhere(tot >= tot.max() - 3).mean(0) + 0.5     # centroid of the disk
    assert abs(br - row) < 2 and abs(bc - col) < 2 and br < size // 2


def test_hills_environment_and_is_sky():
    lon = np.linspace(-np.pi, np.pi, 361)
    hill = R.hill_elevation(lon)
    assert hill.min() > 0 and np.degrees(hill.max()) <= 8.0
    assert R.is_sky(R.direction_from_lon_lat(lon, hill + 1e-3)).all()
    assert not R.is_sky(R.direction_from_lon_lat(lon, hill - 1e-3)).any()
    c = R.hills_environment(R.direction_from_lon_lat(lon, hill * 0.5))
    assert (c[:, 1] > c[:, 0]).all() and (c[:, 1] > c[:, 2]).all()   # green hills
    c = R.hills_environment(R.SUN_DIRECTION)
    assert c.min() > 0.8                                           # the bright sun
    zen = R.hills_environment([0.0, 1.0, 0.0])
    assert zen[2] > 0.6 and zen[0] < 0.3                           # deep blue zenith


def test_equirect_conventions():
    pano = R.environment_to_equirect(lambda d: (d + 1) / 2, 64, 32)
    # centre column looks along -z, row 0 near the zenith, column W/4 toward -x
    assert pano.shape == (32, 64, 3)
    assert pano[16, 32, 2] < 10 and pano[0, 32, 1] > 250 and pano[16, 16, 0] < 10
    lon, lat = R.lon_lat(R.direction_from_lon_lat(0.3, -0.2))
    assert np.isclose(lon, 0.3) and np.isclose(lat, -0.2)


def test_equirect_round_trip_matches_probe():
    size = 256
    probe = R.hills_probe(size).astype(int)
    pano = R.environment_to_equirect(R.hills_environment, 2048, 1024)
    rt = R.equirect_to_spheremap(pano, size).astype(int)
    s, t = R.sphere_map_pixel_st(size)
    _, inside = R.sphere_map_direction(s, t)
    assert not rt[~inside].any()
    away = np.hypot(2 * s - 1, 2 * t - 1) < 0.9
    err = np.abs(rt - probe).max(-1)[away]
    assert err.mean() < 1.0 and np.percentile(err, 99) <= 4, (err.mean(), np.percentile(err, 99))


def test_equirect_bad_input():
    with pytest.raises(BadInputError):
        R.equirect_to_spheremap(np.zeros((4, 4), np.uint8))
    with pytest.raises(BadInputError):
        R.equirect_to_spheremap(np.zeros((4, 8, 3), np.float32))
    rgba = np.full((8, 16, 4), 200, np.uint8)
    out = R.equirect_to_spheremap(rgba, 16)
    assert out.shape == (16, 16, 3) and out.max() == 200


# ----------------------------------------------------------------------------- meshes


def _check_closed_oriented(tris: np.ndarray):
    """Every directed edge exactly once and its reverse exactly once: closed, and the
    winding is consistent across every edge."""
    e = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    key = e[:, 0] * (tris.max() + 1) + e[:, 1]
    rkey = e[:, 1] * (tris.max() + 1) + e[:, 0]
    assert len(np.unique(key)) == len(key)
    assert np.array_equal(np.sort(key), np.sort(rkey))


def _signed_volume(pos, tris):
    a, b, c = pos[tris[:, 0]], pos[tris[:, 1]], pos[tris[:, 2]]
    return np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0


def test_torus_knot_closed_and_outward():
    pos, tris = R.torus_knot_mesh()
    assert pos.dtype == np.float64 and tris.dtype == np.int64
    assert 10000 <= len(tris) <= 20000
    assert tris.min() == 0 and tris.max() == len(pos) - 1
    _check_closed_oriented(tris)
    vol = _signed_volume(pos, tris)
    segments, sides, tube = 320, 24, 0.2
    centres = pos.reshape(segments, sides, 3).mean(1)
    length = np.linalg.norm(np.roll(centres, -1, 0) - centres, axis=1).sum()
    assert vol > 0 and abs(vol / (length * np.pi * tube ** 2) - 1) < 0.05
    # every face normal points away from its ring's centre line
    a, b, c = pos[tris[:, 0]], pos[tris[:, 1]], pos[tris[:, 2]]
    nrm = np.cross(b - a, c - a)
    ring = centres[tris[:, 0] // sides]
    assert (np.einsum("ij,ij->i", nrm, (a + b + c) / 3 - ring) > 0).all()
    # the tube does not pass through itself
    dist = np.linalg.norm(centres[:, None] - centres[None], axis=-1)
    i = np.arange(segments)
    sep = np.abs(i[:, None] - i[None])
    sep = np.minimum(sep, segments - sep)
    assert dist[sep > segments // 16].min() > 2 * tube * 1.2


def test_torus_knot_bad_parameters():
    with pytest.raises(BadInputError):
        R.torus_knot_mesh(p=2, q=4)
    with pytest.raises(BadInputError):
        R.torus_knot_mesh(tube=2.0)


@pytest.mark.parametrize("k", [0, 1, 3])
def test_icosphere(k):
    pos, tris = R.icosphere(k)
    assert len(tris) == 20 * 4 ** k
    assert len(pos) - len(tris) * 3 // 2 + len(tris) == 2          # Euler characteristic
    np.testing.assert_allclose(np.linalg.norm(pos, axis=1), 1.0)
    _check_closed_oriented(tris)
    a, b, c = pos[tris[:, 0]], pos[tris[:, 1]], pos[tris[:, 2]]
    assert (np.einsum("ij,ij->i", np.cross(b - a, c - a), a + b + c) > 0).all()
    assert 0 < _signed_volume(pos, tris) < 4 / 3 * np.pi
