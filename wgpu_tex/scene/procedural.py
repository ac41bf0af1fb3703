"""Procedural default resources, deterministic from a seed and numpy-vectorised.

Owns: the marble solid texture (with its in-memory and on-disk cache), the tileable brick
and wood images, the "synthetic hills" environment with its sphere-map (mirror ball)
probe and equirectangular helpers, and the built-in meshes (torus knot, icosphere).

Noise is value noise on a *periodic* lattice with quintic interpolation; because every
sample grid used here is a regular grid, the tensor-product interpolation is applied one
axis at a time (each step gathers two lattice slabs), which costs O(output) per octave.
"""
from __future__ import annotations

import functools
import math
import os
import sys
from pathlib import Path

import numpy as np

from wgpu_tex.errors import BadInputError
from wgpu_tex.io import cache as _cache   # the one cache file format
from wgpu_tex.truth.sampling import sample

# ----------------------------------------------------------------------------- noise


def _lattice_noise(lattice: np.ndarray, coords) -> np.ndarray:
    """Value noise of a periodic ``lattice`` sampled on the grid ``coords`` (one 1-D array
    of lattice-unit coordinates per lattice axis). Result shape: the coords' lengths."""
    a = lattice
    for ax, c in enumerate(coords):
        n = lattice.shape[ax]
        i0 = np.floor(c)
        f = (c - i0).astype(np.float32)
        w = f * f * f * (f * (f * 6.0 - 15.0) + 10.0)  # quintic fade
        i0 = i0.astype(np.int64) % n
        a0 = np.take(a, i0, axis=ax)
        a1 = np.take(a, (i0 + 1) % n, axis=ax)
        shape = [1] * a.ndim
        shape[ax] = -1
        a = a0 + (a1 - a0) * w.reshape(shape)
    return a


def _turbulence(rng, coords, base, octaves: int) -> np.ndarray:
    """sum_o |noise_o| / 2^o, lattice period ``base * 2^o`` per unit of ``coords`` (``base``
    an int, or one int per axis for anisotropic but still periodic noise), the lattices
    drawn from ``rng``."""
    bases = (base,) * len(coords) if np.isscalar(base) else tuple(base)
    lattices = [rng.uniform(-1.0, 1.0, size=tuple(int(b) << o for b in bases)).astype(np.float32)
                for o in range(octaves)]
    return _turbulence_of(lattices, coords)


def _ramp(v: np.ndarray, stops, colours) -> np.ndarray:
    """Piecewise-linear colour ramp: float (...,) in [0,1] -> float (..., 3)."""
    colours = np.asarray(colours, dtype=np.float32)
    return np.stack([np.interp(v, stops, colours[:, ch]).astype(np.float32)
                     for ch in range(3)], axis=-1)


def _to_u8(rgb: np.ndarray) -> np.ndarray:
    return np.round(np.clip(rgb, 0.0, 1.0) * 255.0).astype(np.uint8)


# ----------------------------------------------------------------------------- marble

MARBLE_VERSION = 2


def _dims(size) -> tuple[int, int, int]:
    """``size`` (int or (X, Y, Z)) -> (X, Y, Z), validated."""
    if isinstance(size, (int, np.integer)) and not isinstance(size, bool):
        dims = (int(size),) * 3
    else:
        try:
            dims = tuple(int(s) for s in size)
        except (TypeError, ValueError):
            raise BadInputError(f"marble size must be an int or (X, Y, Z), got {size!r}") from None
        if len(dims) != 3:
            raise BadInputError(f"marble size must have 3 components (X, Y, Z), got {size!r}")
    if not all(1 <= d <= 1024 for d in dims):
        raise BadInputError(f"marble size components must be in [1, 1024], got {dims}")
    return dims


# The lattices each solid draws from its seed, in the order drawn: (nz, ny, nx) shapes,
# indexed [z][y][x] (the GPU generator, wgsl/solids_gen.wgsl, reads the same values).
SOLID_LATTICES = {
    # vein turbulence (periods 2..32), secondary veins (3..24), tint (3)
    "marble": tuple((2 << o,) * 3 for o in range(5)) + tuple((3 << o,) * 3 for o in range(4))
    + ((3, 3, 3),),
    # ring turbulence (x, z periods 4..32, y 1..8: stretched along the grain), the rings'
    # slow wobble (3), fine streaks along the grain
    "wood": tuple((4 << o, 1 << o, 4 << o) for o in range(4)) + ((3, 3, 3), (32, 4, 32)),
}


def solid_lattices(name: str, seed: int) -> list[np.ndarray]:
    """The random lattices of solid ``name`` for ``seed``: float32 in [-1, 1)."""
    rng = np.random.default_rng(seed)
    return [rng.uniform(-1.0, 1.0, size=shape).astype(np.float32)
            for shape in SOLID_LATTICES[name]]


def _turbulence_of(lattices, coords) -> np.ndarray:
    """sum_o |noise of lattices[o]| / 2^o, each lattice periodic over the unit coords."""
    total = None
    for o, lat in enumerate(lattices):
        term = np.abs(_lattice_noise(lat, [c * n for c, n in zip(coords, lat.shape)]))
        term = term * np.float32(0.5 ** o)
        total = term if total is None else total + term
    return total


def _noise_of(lattice, coords) -> np.ndarray:
    return _lattice_noise(lattice, [c * n for c, n in zip(coords, lattice.shape)])


def _solid_coords(dims):
    """(cz, cy, cx): voxel centres in units of the largest dimension, so non-cubic volumes
    are crops of the same unstretched pattern."""
    from wgpu_tex.io import limits
    X, Y, Z = dims
    limits.check_voxels(X, Y, Z, None, limits.GENERATE_BYTES_PER_VOXEL)
    m = float(max(dims))
    return [(np.arange(k, dtype=np.float64) + 0.5) / m for k in (Z, Y, X)]


def generate_marble(dims: tuple[int, int, int], seed: int = 0) -> np.ndarray:
    """Uncached marble generation: uint8 (Z, Y, X, 3). Coordinates are in units of the
    largest dimension, so non-cubic volumes are crops of the same unstretched pattern."""
    coords = _solid_coords(dims)
    cz, cy, cx = coords
    lat = solid_lattices("marble", seed)
    turb = _turbulence_of(lat[0:5], coords)
    # secondary fine veins and a low-frequency tint come from their own lattices
    turb2 = _turbulence_of(lat[5:9], coords)
    tint = _noise_of(lat[9], coords)
    phase = (cx[None, None, :] + 0.5 * cy[None, :, None] + 0.3 * cz[:, None, None])
    phase = (2.0 * np.pi * 3.0 * phase).astype(np.float32)
    s = np.sin(phase + np.float32(5.0) * turb)
    vein = (1.0 - np.abs(s)) ** 4                      # dark veins at the zero crossings
    s2 = np.sin(np.float32(1.7) * phase + np.float32(6.0) * turb2 + np.float32(1.7))
    vein2 = (1.0 - np.abs(s2)) ** 10 * np.float32(0.5)  # fainter secondary veins
    halo = (1.0 - np.abs(s)) ** 1.5 * np.float32(0.3)   # soft cloudy band around veins
    v = np.clip(np.maximum(np.maximum(vein, vein2), halo) + 0.06 * tint, 0.0, 1.0)
    rgb = _ramp(v, [0.0, 0.3, 0.65, 1.0],
                [(0.95, 0.93, 0.88), (0.85, 0.85, 0.83), (0.58, 0.62, 0.67), (0.33, 0.38, 0.46)])
    rgb += (0.03 * tint)[..., None] * np.array([1.0, 0.6, -0.2], np.float32)
    return _to_u8(rgb)


def generate_wood(dims: tuple[int, int, int], seed: int = 0) -> np.ndarray:
    """Wood: growth rings around the vertical (y) axis through the block's centre,
    uint8 (Z, Y, X, 3), in the marble's coordinates. The ring profile is smooth
    ((1 - cos 2 pi r) / 2)^3 (no jump a rounding difference could flip), its radius
    disturbed by turbulence stretched along the grain and a slow wobble; fine streaks run
    along the grain. ``wgsl/solids_gen.wgsl``'s cs_wood is the same formula on the GPU."""
    coords = _solid_coords(dims)
    cz, cy, cx = coords
    lat = solid_lattices("wood", seed)
    turb = _turbulence_of(lat[0:4], coords)
    wobble = _noise_of(lat[4], coords)
    streak = _noise_of(lat[5], coords)
    r = np.sqrt((cx[None, None, :] - 0.5) ** 2 + (cz[:, None, None] - 0.5) ** 2)
    rr = r.astype(np.float32) * np.float32(10.0) + np.float32(0.35) * turb + np.float32(0.15) * wobble
    ring = (np.float32(0.5) - np.float32(0.5) * np.cos(np.float32(2.0 * np.pi) * rr)) ** 3
    v = np.clip(ring + np.float32(0.08) * streak, 0.0, 1.0)
    rgb = _ramp(v, [0.0, 0.6, 1.0], [(0.78, 0.55, 0.32), (0.66, 0.43, 0.23), (0.40, 0.23, 0.11)])
    return _to_u8(rgb)


SOLIDS = {"marble": generate_marble, "wood": generate_wood}   # the CPU generators


CACHE_MAGIC = _cache.MAGIC
_cache_notes: set = set()


def _note_once(message: str) -> None:
    """Say ``message`` on stderr once per process (the cache is an optimisation only)."""
    if message not in _cache_notes:
        _cache_notes.add(message)
        print(f"wgpu-tex: note: {message}", file=sys.stderr)


def cache_dir() -> Path | None:
    """The per-user cache folder of this platform, from platformdirs'
    ``user_cache_dir("wgpu_tex", appauthor=False)``: on Linux (and other Unix)
    ``$XDG_CACHE_HOME/wgpu_tex`` when that is absolute, else ``~/.cache/wgpu_tex``; on
    macOS ``~/Library/Caches/wgpu_tex`` (``$XDG_CACHE_HOME`` honoured there too); on
    Windows ``%LOCALAPPDATA%\\wgpu_tex\\Cache``. A folder resting on the home needs one:
    HOME non-empty and absolute, or unset and the platform's home found. None when
    there is no such folder: then nothing is cached. Read at call time."""
    import platformdirs
    if sys.platform != "win32" and not os.path.isabs(os.environ.get("XDG_CACHE_HOME", "")):
        home = os.environ.get("HOME")
        if home is None:
            try:
                home = os.fspath(Path.home())
            except (RuntimeError, KeyError, OSError):
                home = ""
        if not os.path.isabs(home):
            return None
    try:
        folder = platformdirs.user_cache_dir("wgpu_tex", appauthor=False)
    except (RuntimeError, ValueError, KeyError, OSError):
        return None
    return Path(folder) if os.path.isabs(folder) else None


def marble_cache_path(size=128, seed: int = 0) -> Path | None:
    """Where the marble of this size and seed is cached (None: no cache folder)."""
    X, Y, Z = _dims(size)
    tag = str(X) if X == Y == Z else f"{X}x{Y}x{Z}"
    folder = cache_dir()
    return None if folder is None else folder / f"marble_{tag}_{int(seed)}_v{MARBLE_VERSION}.rgb"


def _cache_key(params: dict) -> dict:
    return dict(params, format=MARBLE_VERSION)


def _cache_header(params: dict, body: bytes) -> bytes:
    return _cache.header(_cache_key(params), body)


def read_cache(path: Path, params: dict, nbytes: int) -> bytes | None:
    """The body of the cache file at ``path`` when it is safe to read and its header
    (magic, format versions, the ``params`` it was made for, length, SHA-256) matches;
    None otherwise (see :mod:`wgpu_tex.io.cache`: never opens anything but a regular file
    of this user's in a folder no one else can write, never blocks, never reads more than
    the header plus ``nbytes``)."""
    body = _cache.read(path, _cache_key(params), nbytes, root=cache_dir())
    return body if body is not None and len(body) == nbytes else None


def write_cache(path: Path, params: dict, body: bytes) -> None:
    """Write a cache file atomically (not at all in a folder other users can write);
    when the folder cannot be written, say so once and go on without the cache."""
    try:
        _cache.write(path, _cache_key(params), body, root=cache_dir())
    except OSError as exc:
        _note_once(f"cannot write the cache folder {path.parent} "
                   f"({getattr(exc, 'detail', exc)}); working without the cache")


def marble_cache_params(dims, seed: int) -> dict:
    """What a cached marble file's header must say it was made for."""
    return {"kind": "marble", "size": [int(d) for d in dims], "seed": int(seed)}


@functools.lru_cache(maxsize=8)
def _marble_cached(dims: tuple[int, int, int], seed: int) -> np.ndarray:
    X, Y, Z = dims
    path = marble_cache_path(dims, seed)
    params = marble_cache_params(dims, seed)
    nbytes = 3 * X * Y * Z
    data = None if path is None else read_cache(path, params, nbytes)
    if data is not None:
        vol = np.frombuffer(data, dtype=np.uint8).reshape(Z, Y, X, 3).copy()
    else:  # missing, corrupt, made by another version or for other parameters
        vol = generate_marble(dims, seed)
        if path is None:
            _note_once("no cache folder (XDG_CACHE_HOME and HOME unset or not absolute); "
                       "working without the cache")
        else:
            write_cache(path, params, vol.tobytes())
    vol.setflags(write=False)
    return vol


def marble_volume(size=128, seed: int = 0) -> np.ndarray:
    """Marble solid texture, uint8 (Z, Y, X, 3), x fastest: ``vol.tobytes()`` is the raw
    RGB format, voxel (i, j, k) at byte offset 3*(i + X*(j + Y*k)). ``size`` is an int
    (cube) or (X, Y, Z). Cached in memory and on disk (see ``marble_cache_path``); a cache
    file whose header (format, parameters, length, SHA-256) does not match is regenerated. Returns a fresh writable copy."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise BadInputError(f"marble seed must be a whole number >= 0, got {seed!r}")
    return _marble_cached(_dims(size), int(seed)).copy()


# ----------------------------------------------------------------------------- 2-D images


def _image_size(width, height) -> tuple[int, int]:
    w, h = int(width), int(height)
    if not (1 <= w <= 16384 and 1 <= h <= 16384):
        raise BadInputError(f"texture size must be in [1, 16384], got {width}x{height}")
    return w, h


def brick_texture(width: int = 512, height: int = 256, seed: int = 0,
                  rows: int = 4, cols: int = 4) -> np.ndarray:
    """Tileable running-bond brick texture, uint8 (H, W, 3), row 0 = top.

    Seamless by construction: ``rows`` must be even (odd rows are offset by half a brick),
    brick colours are indexed modulo (rows, cols), the noise lattices are periodic over the
    image and the mortar straddles the image border exactly as it does interior joints."""
    w, h = _image_size(width, height)
    rows, cols = int(rows), int(cols)
    if rows < 2 or rows % 2 or cols < 1:
        raise BadInputError(f"brick rows must be even and >= 2, cols >= 1; got {rows}x{cols}")
    rng = np.random.default_rng(seed)
    u = ((np.arange(w) + 0.5) / w * cols)[None, :]
    v = ((np.arange(h) + 0.5) / h * rows)[:, None]
    r = np.floor(v).astype(np.int64)
    uo = u + 0.5 * (r % 2)
    c = np.floor(uo).astype(np.int64) % cols
    bw, bh = w / cols, h / rows
    fu, fv = uo - np.floor(uo), v - r
    edge = np.minimum(np.minimum(fu, 1 - fu) * bw, np.minimum(fv, 1 - fv) * bh)  # px to joint
    half_mortar = max(0.06 * bh, 1.0)
    brick = np.clip((edge - half_mortar) / 1.5, 0.0, 1.0)           # 0 mortar, 1 brick
    bevel = np.clip((edge - half_mortar) / (0.12 * bh), 0.0, 1.0) ** 0.5
    base = np.array([0.62, 0.27, 0.18], np.float32)
    per_brick = base * rng.uniform(0.75, 1.15, (rows, cols, 1)).astype(np.float32)
    per_brick += rng.uniform(-0.04, 0.04, (rows, cols, 3)).astype(np.float32)
    bcol = per_brick[r % rows, c]
    ys, xs = (np.arange(h) + 0.5) / h, (np.arange(w) + 0.5) / w
    coarse = _lattice_noise(rng.uniform(-1, 1, (2 * rows, 2 * cols)).astype(np.float32),
                            [ys * 2 * rows, xs * 2 * cols])
    fine = _lattice_noise(rng.uniform(-1, 1, (h // 4 or 1, w // 4 or 1)).astype(np.float32),
                          [ys * (h // 4 or 1), xs * (w // 4 or 1)])
    grain = rng.uniform(-1, 1, (h, w)).astype(np.float32)
    bcol = bcol * (0.75 + 0.25 * bevel)[..., None] * (1 + 0.10 * coarse + 0.06 * fine)[..., None]
    mcol = np.array([0.72, 0.70, 0.65], np.float32) * (1 + 0.08 * fine + 0.05 * grain)[..., None]
    rgb = mcol + (bcol - mcol) * brick[..., None] + (0.02 * grain)[..., None]
    return _to_u8(rgb)


def wood_texture(width: int = 512, height: int = 512, seed: int = 0,
                 rings: float = 14.0) -> np.ndarray:
    """Wood grain (growth rings seen along a plank, grain running along x), uint8 (H, W, 3),
    row 0 = top; periodic along x (the noise lattices wrap), not along y."""
    w, h = _image_size(width, height)
    rng = np.random.default_rng(seed)
    ys, xs = (np.arange(h) + 0.5) / h, (np.arange(w) + 0.5) / w
    turb = _turbulence(rng, [ys, xs], base=(6, 1), octaves=4)   # stretched along the grain
    y = (ys - 0.5 + 0.07 * math.sin(seed + 1.0))[:, None]
    rr = np.sqrt(y * y + 0.02) * rings + 0.45 * turb
    ring = (rr - np.floor(rr)) ** 3
    fine = _lattice_noise(rng.uniform(-1, 1, (h // 2 or 1, 8)).astype(np.float32),
                          [ys * (h // 2 or 1), xs * 8])
    rgb = _ramp(np.clip(ring + 0.08 * fine, 0, 1), [0.0, 0.6, 1.0],
                [(0.78, 0.55, 0.32), (0.66, 0.43, 0.23), (0.40, 0.23, 0.11)])
    return _to_u8(rgb)


# ----------------------------------------------------------------------------- environment
#
# Longitude/latitude convention (shared by the analytic environment, the equirect helpers
# and the sphere map): lon = atan2(d_x, -d_z), lat = asin(d_y). lon = 0 is -z, i.e. the
# direction the sphere-map camera looks (behind the ball); lon = +-pi is +z, toward the
# camera; lon = +pi/2 is +x. An equirect pano's column is (lon/(2 pi) + 0.5) * W (so its
# centre column looks along -z) and its row is (0.5 - lat/pi) * H (row 0 = zenith).

SUN_ELEVATION = math.radians(35.0)
SUN_AZIMUTH = math.radians(140.0)   # in front of the ball (d_z > 0): visible near its centre
SUN_DIRECTION = np.array([math.cos(SUN_ELEVATION) * math.sin(SUN_AZIMUTH),
                          math.sin(SUN_ELEVATION),
                          -math.cos(SUN_ELEVATION) * math.cos(SUN_AZIMUTH)])
_SUN_RADIUS = math.radians(2.5)


def lon_lat(directions) -> tuple[np.ndarray, np.ndarray]:
    """(lon, lat) in radians of (..., 3) directions (normalised here)."""
    d = np.asarray(directions, dtype=np.float64)
    d = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-300)
    return np.arctan2(d[..., 0], -d[..., 2]), np.arcsin(np.clip(d[..., 1], -1.0, 1.0))


def direction_from_lon_lat(lon, lat) -> np.ndarray:
    """Unit (..., 3) directions of the given longitude / latitude (radians)."""
    lon, lat = np.broadcast_arrays(np.asarray(lon, float), np.asarray(lat, float))
    cl = np.cos(lat)
    return np.stack([cl * np.sin(lon), np.sin(lat), -cl * np.cos(lon)], axis=-1)


def hill_elevation(lon) -> np.ndarray:
    """Elevation angle (radians) of the hilltops at longitude ``lon``: 0.5 to ~8 degrees."""
    lon = np.asarray(lon, dtype=np.float64)
    deg = (3.5 + 2.5 * np.sin(2 * lon + 0.7) + 1.3 * np.sin(5 * lon + 2.1)
           + 0.6 * np.sin(11 * lon + 4.0))
    return np.radians(np.clip(deg, 0.5, None))


def is_sky(directions) -> np.ndarray:
    """True where a direction is above the hill line (sky), False for hills and ground."""
    lon, lat = lon_lat(directions)
    return lat > hill_elevation(lon)


def hills_environment(directions) -> np.ndarray:
    """The analytic "synthetic hills" environment: float RGB in [0, 1], shape (..., 3),
    for (..., 3) directions in world coordinates (y up).

    Sky above the hill line (pale at the horizon to deep blue at the zenith) with a sun
    disk and glow at ``SUN_DIRECTION``; green hills between the horizon and the hill line;
    below the horizon a brown / olive checker of 30-degree longitude sectors and
    15-degree latitude bands, so orientation is visible."""
    d = np.asarray(directions, dtype=np.float64)
    d = d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-300)
    lon, lat = lon_lat(d)
    hill = hill_elevation(lon)
    # sky
    t = np.clip(np.sin(np.maximum(lat, 0.0)), 0, 1)[..., None] ** 0.6
    sky = (1 - t) * np.array([0.80, 0.88, 0.96]) + t * np.array([0.12, 0.30, 0.72])
    cosang = np.clip(d @ SUN_DIRECTION, -1.0, 1.0)
    ang = np.arccos(cosang)
    glow = (0.55 * np.exp(-ang / 0.12) + 0.25 * np.exp(-ang / 0.5))[..., None]
    sky = sky + glow * np.array([1.0, 0.85, 0.5])
    disk = np.clip((_SUN_RADIUS - ang) / math.radians(0.4) + 0.5, 0, 1)[..., None]
    sky = sky + disk * (np.array([1.0, 0.97, 0.85]) - sky)
    # hills: darker toward their base, a slight hue change along the ridge line
    hf = np.clip(lat / hill, 0, 1)[..., None]
    hills = (np.array([0.16, 0.38, 0.12]) * (0.7 + 0.3 * hf)
             + 0.05 * np.sin(3 * lon)[..., None] * np.array([0.5, 0.3, 0.0]))
    # ground checker
    sector = np.floor((lon + np.pi) / np.radians(30.0)).astype(np.int64)
    band = np.floor(-lat / np.radians(15.0)).astype(np.int64)
    checker = ((sector + band) % 2 == 0)[..., None]
    ground = np.where(checker, np.array([0.45, 0.32, 0.18]), np.array([0.32, 0.36, 0.16]))
    ground = ground * (0.75 + 0.25 * np.clip(-lat / (np.pi / 2), 0, 1) ** 0.5)[..., None]
    out = np.where((lat > hill)[..., None], sky, np.where((lat >= 0)[..., None], hills, ground))
    return np.clip(out, 0.0, 1.0)


def sphere_map_direction(s, t) -> tuple[np.ndarray, np.ndarray]:
    """Reflected world direction of sphere-map texture coordinate (s, t), and the mask of
    points inside the ball's disk.

    x = 2s - 1, y = 2t - 1; inside x^2 + y^2 <= 1 the ball normal is
    n = (x, y, sqrt(1 - x^2 - y^2)); the parallel view direction is u = (0, 0, -1);
    d = u - 2 n (n . u) = (2 n_z x, 2 n_z y, 2 n_z^2 - 1), a unit vector. The centre
    reflects back at the camera (d = +z), the rim to d = -z. Outside the disk (and at the
    rim) n_z is clipped to 0, giving d = (0, 0, -1): no NaN anywhere."""
    s, t = np.broadcast_arrays(np.asarray(s, dtype=np.float64), np.asarray(t, dtype=np.float64))
    x, y = 2.0 * s - 1.0, 2.0 * t - 1.0
    r2 = x * x + y * y
    inside = r2 <= 1.0
    nz = np.sqrt(np.clip(1.0 - r2, 0.0, None))
    x, y = np.where(inside, x, 0.0), np.where(inside, y, 0.0)
    d = np.stack([2 * nz * x, 2 * nz * y, 2 * nz * nz - 1.0], axis=-1)
    return d, inside


def sphere_map_pixel_st(size: int) -> tuple[np.ndarray, np.ndarray]:
    """(s, t) of the pixel centres of a size x size sphere map, shape (size, size):
    s = (col + 0.5)/size, t = 1 - (row + 0.5)/size (row 0 = top = t near 1)."""
    c = (np.arange(size) + 0.5) / size
    return np.meshgrid(c, 1.0 - c)


def _check_size(size) -> int:
    size = int(size)
    if not 1 <= size <= 8192:
        raise BadInputError(f"sphere-map size must be in [1, 8192], got {size}")
    return size


def hills_probe(size: int = 256, samples: int = 1) -> np.ndarray:
    """The "synthetic hills" sphere map (a mirror ball under a parallel view), uint8
    (size, size, 3): each pixel centre's (s, t) from ``sphere_map_pixel_st`` is turned into
    a direction by ``sphere_map_direction`` and shaded with ``hills_environment``; pixels
    outside the disk are black. ``samples`` > 1 averages a samples x samples sub-grid
    (sub-samples outside the disk count as black)."""
    size, k = _check_size(size), int(samples)
    if not 1 <= k <= 8:
        raise BadInputError(f"samples must be in [1, 8], got {samples}")
    acc = np.zeros((size, size, 3))
    for a in range(k):
        for b in range(k):
            c = (np.arange(size) + (a + 0.5) / k) / size
            r = (np.arange(size) + (b + 0.5) / k) / size
            s, t = np.meshgrid(c, 1.0 - r)
            d, inside = sphere_map_direction(s, t)
            acc += np.where(inside[..., None], hills_environment(d), 0.0)
    return _to_u8(acc / (k * k))


def environment_to_equirect(env_fn, width: int = 1024, height: int = 512) -> np.ndarray:
    """Render ``env_fn`` ((...,3) directions -> float RGB in [0,1]) to an equirect pano,
    uint8 (height, width, 3), sampled at pixel centres with the lon/lat convention above."""
    w, h = _image_size(width, height)
    lon = ((np.arange(w) + 0.5) / w - 0.5) * 2 * np.pi
    lat = (0.5 - (np.arange(h) + 0.5) / h) * np.pi
    d = direction_from_lon_lat(lon[None, :], lat[:, None])
    return _to_u8(np.asarray(env_fn(d), dtype=np.float64))


def equirect_to_spheremap(pano: np.ndarray, size: int = 256) -> np.ndarray:
    """Resample an equirect pano (uint8 (H, W, 3), or 4 channels: alpha dropped) into a
    sphere map, uint8 (size, size, 3): bilinear, wrapping horizontally, clamped at the
    poles; outside the disk black. Same geometry as ``hills_probe``."""
    pano = np.asarray(pano)
    if pano.ndim != 3 or pano.shape[2] not in (3, 4) or pano.shape[0] < 1 or pano.shape[1] < 1:
        raise BadInputError(f"panorama must be (H, W, 3|4), got shape {pano.shape}")
    if pano.dtype != np.uint8:
        raise BadInputError(f"panorama must be uint8, got {pano.dtype}")
    size = _check_size(size)
    d, inside = sphere_map_direction(*sphere_map_pixel_st(size))
    lon, lat = lon_lat(d)
    uv = np.stack([lon / (2 * np.pi) + 0.5, 0.5 - lat / np.pi], -1)
    out = sample(pano[..., :3], uv, "linear", ("repeat", "clamp"))
    out = np.where(inside[..., None], out, 0.0)
    return np.round(np.clip(out, 0, 255)).astype(np.uint8)


# ----------------------------------------------------------------------------- meshes


def torus_knot_mesh(p: int = 2, q: int = 3, segments: int = 320, sides: int = 24,
                    radius: float = 1.0, tube: float = 0.2):
    """A closed (p, q) torus-knot tube: (positions float64 (V, 3), triangles int64 (T, 3)),
    counter-clockwise seen from outside; T = 2 * segments * sides (15360 by default).

    Centre line: c(phi) = ((R + r cos q phi) cos p phi, (R + r cos q phi) sin p phi,
    -r sin q phi) with R = radius, r = radius / 2. The tube frame uses the unit offset
    from the torus core circle, which is exactly perpendicular to the tangent, so the
    frame is analytic and periodic: the seam closes by index wrap."""
    p, q, segments, sides = int(p), int(q), int(segments), int(sides)
    if p < 1 or q < 1 or math.gcd(p, q) != 1:
        raise BadInputError(f"torus knot needs coprime p, q >= 1, got ({p}, {q})")
    if segments < 3 or sides < 3 or not (0 < tube < radius):
        raise BadInputError("torus knot needs segments, sides >= 3 and 0 < tube < radius")
    R, r = float(radius), float(radius) / 2.0
    phi = np.arange(segments) * (2 * np.pi / segments)
    cp, sp, cq, sq = np.cos(p * phi), np.sin(p * phi), np.cos(q * phi), np.sin(q * phi)
    centre = np.stack([(R + r * cq) * cp, (R + r * cq) * sp, -r * sq], axis=-1)
    dc = np.stack([-r * q * sq * cp - (R + r * cq) * p * sp,
                   -r * q * sq * sp + (R + r * cq) * p * cp,
                   -r * q * cq], axis=-1)
    T = dc / np.linalg.norm(dc, axis=-1, keepdims=True)
    N = np.stack([cq * cp, cq * sp, -sq], axis=-1)      # unit, perpendicular to T
    B = np.cross(T, N)
    th = np.arange(sides) * (2 * np.pi / sides)
    ring = np.cos(th)[None, :, None] * N[:, None] + np.sin(th)[None, :, None] * B[:, None]
    positions = (centre[:, None] + tube * ring).reshape(-1, 3)
    i = np.arange(segments)[:, None]
    j = np.arange(sides)[None, :]
    v00 = i * sides + j
    v10 = ((i + 1) % segments) * sides + j
    v01 = i * sides + (j + 1) % sides
    v11 = ((i + 1) % segments) * sides + (j + 1) % sides
    # d/dtheta x d/dphi points outward, so (v00, v01, v11) is counter-clockwise outside
    tris = np.stack([np.stack([v00, v01, v11], -1), np.stack([v00, v11, v10], -1)], axis=2)
    return positions, tris.reshape(-1, 3).astype(np.int64)


def icosphere(subdivisions: int = 2):
    """Unit icosphere: (positions float64 (V, 3), triangles int64 (T, 3)), CCW outward;
    T = 20 * 4^subdivisions."""
    k = int(subdivisions)
    if not 0 <= k <= 7:
        raise BadInputError(f"icosphere subdivisions must be in [0, 7], got {subdivisions}")
    g = (1 + math.sqrt(5)) / 2
    v = np.array([[-1, g, 0], [1, g, 0], [-1, -g, 0], [1, -g, 0], [0, -1, g], [0, 1, g],
                  [0, -1, -g], [0, 1, -g], [g, 0, -1], [g, 0, 1], [-g, 0, -1], [-g, 0, 1]],
                 dtype=np.float64)
    f = np.array([[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9],
                  [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2],
                  [3, 2, 6], [3, 6, 8], [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10],
                  [8, 6, 7], [9, 8, 1]], dtype=np.int64)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    for _ in range(k):
        edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        uniq, inv = np.unique(edges, axis=0, return_inverse=True)
        mid = v[uniq[:, 0]] + v[uniq[:, 1]]
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)
        m = inv.reshape(3, -1) + len(v)                   # midpoints of edges 01, 12, 20
        a, b, c = f[:, 0], f[:, 1], f[:, 2]
        f = np.concatenate([np.stack([a, m[0], m[2]], 1), np.stack([b, m[1], m[0]], 1),
                            np.stack([c, m[2], m[1]], 1), np.stack([m[0], m[1], m[2]], 1)])
        v = np.concatenate([v, mid])
    return v, f


def crate_image(size: int = 256, seed: int = 0) -> np.ndarray:
    """A wooden crate's side, uint8 (size, size, 4), row 0 = top: horizontal planks with
    grain, a dark frame and a diagonal brace from the bottom-left to the top-right, so
    that a flipped or mirrored texture shows."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:size, 0:size] / float(size)
    plank = np.floor(y * 5).astype(int)
    shade = 0.85 + 0.15 * rng.random(5)[plank]
    grain = 0.9 + 0.1 * np.sin(40.0 * x + 6.0 * np.sin(7.0 * y + plank) + plank * 1.7)
    seam = np.abs(y * 5 - np.round(y * 5)) < 0.03
    wood = np.array([0.92, 0.70, 0.44])
    rgb = wood * (shade * grain)[..., None]
    rgb[seam] *= 0.55
    border = 0.09
    frame = (x < border) | (x > 1 - border) | (y < border) | (y > 1 - border)
    brace = np.abs((1.0 - y) - x) < border * 0.75       # bottom-left to top-right
    dark = np.array([0.58, 0.40, 0.22]) * grain[..., None]
    rgb = np.where((frame | brace)[..., None], dark, rgb)
    out = np.empty((size, size, 4), np.uint8)
    out[..., :3] = np.clip(np.round(rgb * 255), 0, 255)
    out[..., 3] = 255
    return out


def crate_mesh():
    """The uv technique's built-in model: a unit cube, each face (4 vertices of its own)
    mapped to the whole crate image upright (uv v up: v = 1 at the face's top edge; the
    top and bottom faces have their image's top toward -z), with one material."""
    from wgpu_tex.scene.material import Material, MeshPart
    from wgpu_tex.scene.mesh import Mesh
    faces = [  # (normal, right, up) of each face, seen from outside
        ((0, 0, 1), (1, 0, 0), (0, 1, 0)), ((0, 0, -1), (-1, 0, 0), (0, 1, 0)),
        ((1, 0, 0), (0, 0, -1), (0, 1, 0)), ((-1, 0, 0), (0, 0, 1), (0, 1, 0)),
        ((0, 1, 0), (1, 0, 0), (0, 0, -1)), ((0, -1, 0), (1, 0, 0), (0, 0, 1))]
    pos, nor, uv, tri = [], [], [], []
    for n, r, u in faces:
        n, r, u = (np.asarray(v, float) for v in (n, r, u))
        base = len(pos)
        for a, b in ((0, 0), (1, 0), (1, 1), (0, 1)):
            pos.append(0.5 * n + (a - 0.5) * r + (b - 0.5) * u)
            nor.append(n)
            uv.append((a, b))
        tri += [(base, base + 1, base + 2), (base, base + 2, base + 3)]
    material = Material(name="crate", image=crate_image(), image_name="crate (procedural)")
    return Mesh(np.array(pos), np.array(tri), normals=np.array(nor), uvs=np.array(uv),
                parts=(MeshPart(0, len(tri), material),), name="crate")
