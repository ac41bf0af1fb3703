"""``wgpu-tex batch`` and :func:`batch`: many renders in one run, one renderer per process.

A job is the argument list of the ``render`` subcommand, parsed by the same parser the
command line uses, so a manifest row takes any render option without this module naming
it: column ``technique`` is the positional, every other column ``foo_bar`` becomes
``--foo-bar VALUE`` (a flag when the option takes no value), ``views`` N turns the row
into N rotations about y, ``views`` sphere:N / hemisphere:N / random:N into N sampled
cameras (:mod:`wgpu_tex.apps.view_sampling`; ``{view}`` in its output paths). Rows come
from a CSV or JSON-lines manifest or from the shorthand
``batch carve mirror --models 'm/*.obj' --views 8 -o ...``. A file a manifest cell
names (model, texture, output, extra outputs) is relative to the manifest's folder
unless absolute; paths on the command line (--set, --models, -o) are relative to the
current folder.

Executors: ``local`` (this process, or ``--jobs N`` spawned worker processes fed from a
queue, each with its own device) and ``dask`` (an existing scheduler at ``--address``, or
a local cluster; each worker keeps its own renderer; at most 2 jobs per worker thread
are submitted at once and each future is released once its result is here, so the
workers' memory stays flat; every path a job names is made absolute before it leaves
the driver; every output, extra arrays included, comes back to the driver, which
makes the folders and writes the files). ``--adapter N|all`` picks each rendering
process's adapter by index (``WGPU_TEX_ADAPTER=index:N``), ``--resources GPU=1``
submits each dask job needing that worker resource (one renderer per GPU). Outputs are
written atomically; a job whose output exists is skipped unless forced; a failing job is
reported with its row and the others go on.

Refused before any job runs, with one line (exit status 2): a manifest row whose output
(or --depth/--normals/--coverage/--float) lies outside the manifest's folder (``..``, an
absolute path, ``~``; checked on the path as written, symlinks not followed) unless
``--allow-outside``; paths on the command line (-o, --set) are the user's and may go
anywhere. An output template with a field other than ``{model} {technique} {view} {row}``
or a format other than ``[[fill]align][0][width][d|s]`` with width at most
:data:`MAX_WIDTH`; ``views`` outside 1..:data:`MAX_VIEWS`; ``--jobs`` outside
1..:data:`MAX_JOBS`. A batch removes, next to its outputs, only io.atomic's own stale
temporaries (:func:`remove_stale_temporaries`); a worker process dies with its driver.

In one process the jobs share more than the renderer: each model and texture file is
loaded once while an object drawing it is kept (the objects are kept least recently used
first out within a byte budget, ``WGPU_TEX_BATCH_CACHE``, default 512 MiB:
:mod:`wgpu_tex.apps.object_cache`), each distinct scene object is made once and turned to each job's rotation
(its GPU state stays), a mesh is uploaded once for all the objects drawing it (the
renderer's cache), the next job's frame is encoded and submitted before this one's
pixels are read back (``IN_FLIGHT``), and a writer thread encodes and writes each PNG
while the next job renders."""
from __future__ import annotations

import argparse
import collections
import contextlib
import csv
import functools
import glob
import io
import json
import os
import platform
import re
import shlex
import stat
import string
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from wgpu_tex.apps import outputs, tiles
from wgpu_tex.apps.object_cache import ByteLRU, WeakMemo, resources_of
from wgpu_tex.io import save_image
from wgpu_tex.io.atomic import TEMP_GLOBS, host_tag, temp_owner
from wgpu_tex.errors import BadInputError

EXECUTORS = ("local", "dask")
TRUE = ("1", "true", "yes", "y", "on")
FALSE = ("", "0", "false", "no", "n", "off")
OUTPUT_PATHS = ("--output", "--model", "--depth", "--normals", "--coverage", "--float", "--camera",
                "--ids")
OUTPUT_DESTS = ("output", "depth", "normals", "coverage", "float_image", "camera",
                "ids")   # files written
FIELDS = ("model", "technique", "view", "row")   # an output template's placeholders
MAX_WIDTH = 32           # the widest format width a template field may ask for
MAX_VIEWS = 100_000      # views per row (manifest column or --views)
MAX_JOBS = 64            # --jobs: worker processes, each with its own device
STALE_SECONDS = 15 * 60  # an own temporary this old is stale even if its pid is alive
DASK_CONNECT_TIMEOUT = 10   # seconds to reach a dask scheduler at --address


class Refusal(BadInputError):
    """A limit or a path a batch refuses before any job runs (the whole batch, not a row)."""


def _short(text, limit: int = 80) -> str:
    text = repr(text)
    return text if len(text) <= limit else text[:limit - 4] + "...'"


def texture_dests() -> tuple[str, ...]:
    """The argument names of every technique's texture flag (--volume, --envmap, ...)."""
    from wgpu_tex import techniques
    return tuple(dict.fromkeys(t.texture.dest for t in techniques.registry().values()))


def path_options() -> tuple[str, ...]:
    """The flags whose manifest cell names a file: outputs, the model, every technique's
    texture flag and its options that name files."""
    from wgpu_tex import techniques
    flags = list(OUTPUT_PATHS)
    for t in techniques.registry().values():
        flags.append(t.texture.flag)
        flags += [o.cli_flag for o in t.cli_options if o.path and o.cli_flag]
    return tuple(dict.fromkeys(flags))


@dataclass
class Job:
    """One render: ``argv`` for the ``render`` subcommand; ``row`` its place in the input
    (1-based) and ``where`` how to name that place in a message."""
    row: int
    argv: list[str]
    where: str = ""
    error: str | None = None     # a row that could not even be turned into arguments
    args: argparse.Namespace | None = field(default=None, repr=False, compare=False)


@dataclass
class Result:
    row: int
    where: str
    status: str                  # "ok", "skipped" (output exists) or "failed"
    output: str | None = None
    error: str | None = None
    seconds: float = 0.0
    worker: str = ""
    image: object = field(default=None, repr=False)   # outputs.Rendered, on its way back


# -- rows -> argument lists -------------------------------------------------------------
@functools.lru_cache(maxsize=1)
def render_parser() -> argparse.ArgumentParser:
    """The command line's ``render`` arguments (options.add_render_arguments); its errors
    raise BadInputError."""
    from wgpu_tex.apps.options import add_render_arguments, allow_negative_values
    parser = argparse.ArgumentParser(prog="wgpu-tex render", add_help=True)
    add_render_arguments(parser)
    allow_negative_values(parser)          # a row's --look-at -3,0,0 ... as the CLI's

    def error(message):
        raise BadInputError(message)
    parser.error = error
    return parser


def parse_job(argv: list[str]) -> argparse.Namespace:
    try:
        return render_parser().parse_args(argv)
    except SystemExit:  # -h in a row
        raise BadInputError("a row asked for help instead of a render") from None


def _option(column: str) -> str:
    return "--" + column.strip().lstrip("-").replace("_", "-")


def _action_for(column):
    """The render option a column's ``--foo-bar=...`` resolves to, as the parser resolves
    it (a unique abbreviation included); None when it names none."""
    if not isinstance(column, str):
        return None
    parser = render_parser()
    actions, opt = parser._option_string_actions, _option(column)
    if opt in actions:
        return actions[opt]
    if not parser.allow_abbrev:
        return None
    found = {id(a): a for s, a in actions.items() if s.startswith("--") and s.startswith(opt)}
    return next(iter(found.values())) if len(found) == 1 else None


_SPEC = re.compile(r"(?:(?P<fill>[^{}/\\\x00-\x1f])?(?P<align>[<>=^]))?(?P<zero>0)?"
                   r"(?P<width>[0-9]+)?(?P<type>[ds])?\Z", re.S)


def check_template(template: str, what: str = "output") -> None:
    """Refuse an output template before any formatting: fields other than
    :data:`FIELDS`, conversions (``!r``), nested or unbounded formats; a format spec is
    ``[[fill]align][0][width][d|s]`` with width at most :data:`MAX_WIDTH`."""
    def refuse(reason):
        raise Refusal(f"{what} {_short(template)}: {reason}")
    try:
        parts = list(string.Formatter().parse(template))
    except ValueError as exc:
        refuse(f"{exc} (write {{{{ and }}}} for a literal brace)")
    for _, name, spec, conversion in parts:
        if name is None:
            continue
        if name not in FIELDS:
            refuse(f"unknown field {{{_short(name, 40)[1:-1]}}} (fields: {', '.join(FIELDS)})")
        if conversion:
            refuse(f"{{{name}!{conversion}}}: no conversions allowed")
        m = _SPEC.match(spec or "")
        if not m:
            refuse(f"format {_short(spec, 40)} not allowed: use [[fill]align][0][width][d], "
                   f"width at most {MAX_WIDTH}")
        width = m["width"]
        if width and (len(width) > 3 or int(width) > MAX_WIDTH):
            refuse(f"format width {width[:20]}{'...' if len(width) > 20 else ''} is over the "
                   f"limit of {MAX_WIDTH}")


def check_views(value, what: str = "views") -> int:
    """``views`` as a number in 1..:data:`MAX_VIEWS`, else a refusal naming the limit."""
    if isinstance(value, float) and value.is_integer():    # JSON 3.0
        value = int(value)
    text = str(value).strip()
    try:
        n = int(text) if len(text) <= 12 and not isinstance(value, bool) else None
    except ValueError:
        n = None
    if n is None or not 1 <= n <= MAX_VIEWS:
        raise Refusal(f"{what} must be a whole number from 1 to {MAX_VIEWS}, "
                      f"got {_short(value, 40)}")
    return n


def check_jobs(n) -> int:
    """``--jobs`` / ``workers`` in 1..:data:`MAX_JOBS`, else a refusal naming the limit."""
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= MAX_JOBS:
        raise Refusal(f"--jobs must be from 1 to {MAX_JOBS}, got {n!r}")
    return n


def _values(column: str, value, action) -> list[str]:
    """The argument strings for one cell (empty: the column is not given)."""
    opt = _option(column)
    if value is None:
        return []
    if action is not None and action.nargs == 0:       # a flag
        text = str(value).strip().lower()
        if isinstance(value, bool) or text in TRUE + FALSE:
            return [opt] if (value is True or text in TRUE) else []
        raise BadInputError(f"column {column!r} is a flag: give true or false, not {value!r}")
    if isinstance(value, (list, tuple)):
        parts = [str(v) for v in value]
        single = action is None or action.nargs in (None, "?")
        return [f"{opt}={','.join(parts)}"] if single else [opt, *parts]
    text = str(value)
    if text.strip() == "":
        return []
    if action is not None and action.nargs not in (None, "?"):
        return [opt, *shlex.split(text)]
    return [f"{opt}={text}"]       # '=': a value may start with '-' (-30,0,0)


def row_to_argv(row: dict) -> list[str]:
    """A manifest row (column -> value) as ``render`` arguments; no option is named here."""
    actions = render_parser()._option_string_actions
    tech = row.get("technique")
    if tech is None or str(tech).strip() == "":
        raise BadInputError("no technique in this row")
    argv = [str(tech).strip()]
    for column, value in row.items():
        if column.strip() in ("technique", ""):
            continue
        argv += _values(column, value, actions.get(_option(column)))
    return argv


def _name(path) -> str:
    """``{model}``: the file's stem, or NAME of builtin:NAME."""
    text = str(path) if path else ""
    return text.split(":", 1)[1] if text.startswith("builtin:") else Path(text).stem


def expand_views(row: dict, row_no: int) -> list[dict]:
    """``views`` N: N copies of the row turned about y (after its ``rotate``; with ``up``,
    y is the model's up axis, the up turn coming first), evenly spaced; ``views``
    sphere:N, hemisphere:N, random:N...: N copies, each with a sampled camera (``view``,
    ``distance``: :mod:`wgpu_tex.apps.view_sampling`); ``{model}``, ``{technique}``,
    ``{view}``, ``{row}`` filled in in ``output`` and every other file the row writes."""
    from wgpu_tex.apps.options import triple
    from wgpu_tex.apps.turntable import turntable_rotations
    if None in row:   # csv.DictReader's key for cells past the header's columns
        raise BadInputError(f"more cells than columns: {row[None]!r} past the last column")
    row = dict(row)
    views = row.pop("views", None)
    spec = view_spec(views, row.pop("views_seed", None), row.pop("views_distance", None))
    n = spec.count if spec is not None and not spec.orbits else 0
    templates = _template_columns(row)
    for column in templates:
        check_template(row[column], "output" if column == "output" else column)
    rots = [None]
    cameras = orbit_cells(row, spec) if spec is not None and spec.orbits else None
    if cameras is not None:
        rots = [None] * len(cameras)
    if n:
        base = row.get("rotate")
        base = (triple(",".join(map(str, base)) if isinstance(base, (list, tuple)) else base)
                if base not in (None, "") else (0.0, 0.0, 0.0))
        rots = turntable_rotations(base, n)
    out = []
    for i, rot in enumerate(rots):
        r = dict(row)
        if rot is not None:
            r["rotate"] = ",".join(repr(float(a)) for a in rot)
        if cameras is not None:
            r.update(cameras[i])
        fields = {"model": _name(row.get("model")) or "default",
                  "technique": row.get("technique"), "view": i, "row": row_no}
        for column in templates:
            try:
                r[column] = r[column].format(**fields)
            except (KeyError, IndexError, ValueError) as exc:
                raise BadInputError(f"{column} {r[column]!r}: cannot fill in {exc} "
                                    "(fields: model, technique, view, row)") from None
        out.append(r)
    return out


def _template_columns(row: dict) -> list[str]:
    """The cells of ``row`` that name a file it writes (output, depth, normals, camera,
    ids, ...): each is a template with the fields of :data:`FIELDS`."""
    out = []
    for column, value in row.items():
        action = _action_for(column) if column != "output" else None
        if isinstance(value, str) and (column == "output" or (
                action is not None and action.dest in OUTPUT_DESTS)):
            out.append(column)
    return out


def view_spec(views, seed=None, distance=None, what: str = "views"):
    """A row's ``views`` cell (and its ``views_seed`` / ``views_distance`` cells) as a
    :class:`wgpu_tex.apps.view_sampling.ViewSpec`; None when the row has none. A bad
    spec is a :class:`Refusal` (nothing runs)."""
    from wgpu_tex.apps.view_sampling import ViewSpec, parse_views
    if views not in (None, "") and ":" not in str(views) and seed in (None, "") \
            and distance in (None, ""):
        return ViewSpec("turn", check_views(views, what))     # N: turns, as before
    if views in (None, ""):
        if any(v not in (None, "") for v in (seed, distance)):
            raise Refusal("views_seed / views_distance need a views column (e.g. random:N)")
        return None
    try:
        return parse_views(views, MAX_VIEWS, what, seed=seed, distance=distance)
    except Refusal:
        raise
    except BadInputError as exc:
        raise Refusal(str(exc)) from None


def orbit_cells(row: dict, spec) -> list[dict]:
    """Each sampled view's camera cells (``view``, ``distance``) for ``row``; a row that
    sets its own camera (view, look_at; distance when the spec gives one) is refused."""
    from wgpu_tex.apps.view_sampling import sample
    taken = ("view", "look_at") + (("distance",) if spec.distance is not None else ())
    own = [c for c, v in row.items() if v not in (None, "") and _action_for(c) is not None
           and _action_for(c).dest in taken]
    if own:
        raise Refusal(f"views {spec.kind}:{spec.count} places each view's camera: the row's "
                      f"own {', '.join(own)} cannot go with it")
    return sample(spec)


def relative_to(row: dict, base) -> dict:
    """``row`` with each file it names (model, textures, outputs) read from the folder
    ``base`` (a manifest's folder) unless the path is absolute (``~`` expanded) or a
    ``builtin:`` name."""
    out, here = dict(row), str(base) in ("", ".")
    flags = path_options()
    for column, value in row.items():
        action = _action_for(column)
        if (action is None or not set(action.option_strings) & set(flags)
                or not isinstance(value, str) or not value.strip()):
            continue
        path = os.path.expanduser(value.strip())
        if not path.startswith("builtin:"):
            out[column] = path if here or os.path.isabs(path) else os.path.join(base, path)
    return out


def _inside(path: str, roots) -> bool:
    """``path`` (relative: to the current folder) lies in one of ``roots``, both as written
    (``..`` folded) and once symbolic links are resolved: a link inside the folder that
    points out of it (one a manifest's archive brought along) leads outside."""
    written, real = os.path.normpath(os.path.abspath(path)), os.path.realpath(path)
    for root in roots:
        if _within(written, os.path.normpath(os.path.abspath(root))) and _within(
                real, os.path.realpath(root)):
            return True
    return False


def _inside_as_written(path: str, roots) -> bool:
    written = os.path.normpath(os.path.abspath(path))
    return any(_within(written, os.path.normpath(os.path.abspath(r))) for r in roots)


def _within(path: str, root: str) -> bool:
    with contextlib.suppress(ValueError):    # another drive
        return os.path.commonpath([path, root]) == root
    return False


def _trusted_roots(defaults: dict) -> list[str]:
    """The folders the command line's own output paths (--set) name: a row may write there
    too. A template's folder is its text up to the first field."""
    roots = []
    for column, value in defaults.items():
        action = _action_for(column)
        if action is not None and action.dest in OUTPUT_DESTS and isinstance(value, str):
            fixed = os.path.expanduser(value.strip()).split("{", 1)[0]
            roots.append(os.path.dirname(fixed) or os.curdir)
    return roots


def check_inside(job: Job, cells: dict, roots, base) -> None:
    """Refuse ``job`` if a file it writes lies outside ``roots``; the refusal names the row
    and the cell. ``cells``: the row's own cells, column -> (as written, as used)."""
    try:
        args = job.args = parse_job(job.argv)
    except BadInputError:
        return                       # the row fails in plan(): it never renders
    named = {}
    for column, (written, used) in cells.items():
        action = _action_for(column)
        if action is not None and action.dest in OUTPUT_DESTS:
            named[action.dest] = (column, written, used)
    for dest in OUTPUT_DESTS:
        path = getattr(args, dest, None)
        if path is None or _inside(path, roots):
            continue
        column, written, used = named.get(dest, (None, path, None))
        if column is not None and used == path:
            cell = f"column {column!r} = {_short(written)}"
        else:                        # a value that came in through another cell
            cell = f"option {_flag(dest)} = {_short(path)}"
        if _inside_as_written(path, roots):
            cell += " (through a symbolic link)"
        raise Refusal(f"{job.where}: {cell} is outside the manifest's folder "
                      f"{_short(os.path.abspath(base))} (pass --allow-outside to write there)")


def _flag(dest: str) -> str:
    for action in render_parser()._actions:
        if action.dest == dest and action.option_strings:
            return action.option_strings[-1]
    return dest


def _rows_to_jobs(rows, defaults: dict, base=None, allow_outside: bool = False) -> list[Job]:
    """(row number, where, row dict or an error) -> jobs, views expanded; the rows' own
    paths relative to ``base`` when given (``defaults``' stay as given). With ``base``
    and not ``allow_outside`` a file a row writes must lie in ``base`` (or a folder
    ``defaults`` name). A limit (views, template) or a path outside raises
    :class:`Refusal` naming the row: nothing runs."""
    jobs = []
    roots = None if base is None or allow_outside else [base, *_trusted_roots(defaults)]
    for row_no, where, row in rows:
        if isinstance(row, str):
            jobs.append(Job(row_no, [], where, row))
            continue
        try:
            given = {k: v for k, v in row.items() if v is not None and v != ""}
            if base is not None:
                given = relative_to(given, base)
            views = expand_views({**defaults, **given}, row_no)   # an empty cell: not given
            for i, r in enumerate(views):
                job = Job(row_no, row_to_argv(r), where + (f" view {i}" if len(views) > 1 else ""))
                if roots is not None:
                    check_inside(job, {k: (row[k], r.get(k)) for k in given}, roots, base)
                jobs.append(job)
        except Refusal as exc:
            text = str(exc)
            raise Refusal(text if text.startswith(where) else f"{where}: {text}") from None
        except (BadInputError, ValueError, TypeError) as exc:
            jobs.append(Job(row_no, [], where, " ".join(str(exc).split())))
    return jobs


def read_manifest(path) -> list[tuple[int, str, dict | str]]:
    """(row number, "FILE row N (line L)", row) for each data row of a CSV or JSON-lines
    file; a JSON line that does not parse is kept as its error message."""
    path = Path(path)
    if not path.exists():
        raise BadInputError("manifest not found", path)
    text = _manifest_text(path)
    first = next((ln.strip() for ln in text.splitlines() if ln.strip()), "")
    rows = []
    if first.startswith("["):   # a JSON array of rows
        try:
            data = json.loads(text)
        except ValueError as exc:
            raise BadInputError(f"not JSON: {exc}", path) from None
        except RecursionError:
            raise BadInputError("JSON nested too deeply (a manifest is an array of flat "
                                "objects)", path) from None
        if not isinstance(data, list):
            raise BadInputError(f"expected a JSON array of rows, got {type(data).__name__}",
                                path)
        return [(k, f"{path} row {k}", r if isinstance(r, dict) else "not a JSON object")
                for k, r in enumerate(data, 1)]
    if path.suffix.lower() in (".jsonl", ".ndjson", ".json") or first.startswith("{"):
        for line_no, line in enumerate(text.splitlines(), 1):
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            where = f"{path} row {len(rows) + 1} (line {line_no})"
            try:
                row = json.loads(line)
                if not isinstance(row, dict):
                    raise ValueError(f"expected an object {{...}}, got {type(row).__name__}")
            except ValueError as exc:
                row = f"not a JSON object: {exc}"
            except RecursionError:
                row = "not a JSON object: nested too deeply (a row is a flat object)"
            rows.append((len(rows) + 1, where, row))
        return rows
    reader = csv.DictReader(io.StringIO(text, newline=""))   # quoted newlines stay
    if not reader.fieldnames or "technique" not in [f.strip() for f in reader.fieldnames]:
        raise BadInputError("CSV manifest needs a header line with a 'technique' column",
                            path, "line 1")
    try:
        for row in reader:
            row = {(k.strip() if k else k): v for k, v in row.items()}
            rows.append((len(rows) + 1, f"{path} row {len(rows) + 1} (line {reader.line_num})",
                         row))
    except csv.Error as exc:      # a field over csv's limit, a NUL byte, a stray quote
        raise BadInputError(f"not CSV: {exc}", path, f"line {reader.line_num + 1}") from None
    return rows


MAX_MANIFEST_BYTES = 256 * 2**20


def _manifest_text(path: Path) -> str:
    """The manifest's text (UTF-8, a byte-order mark allowed); a file over
    :data:`MAX_MANIFEST_BYTES` or not UTF-8 is refused naming the line and byte."""
    from wgpu_tex.io._checks import open_regular
    with open_regular(path, MAX_MANIFEST_BYTES) as f:
        data = f.read()
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise BadInputError(f"not UTF-8: byte {exc.start} (line {line}) is "
                            f"0x{data[exc.start]:02x}; save the manifest as UTF-8",
                            path) from None


def shorthand_rows(techniques, models, views, output: str) -> list[tuple[int, str, dict]]:
    """Every technique x model (techniques that make their own geometry once) x view."""
    from wgpu_tex import techniques as registry
    paths = []
    for pattern in models or []:
        found = sorted(glob.glob(pattern)) if glob.has_magic(pattern) else [pattern]
        if not found:
            raise BadInputError(f"--models {pattern!r} matches no file")
        paths += found
    rows = []
    for tech in techniques:
        generated = registry.get(tech).compute is not None
        for model in ([None] if generated or not paths else paths):
            row = {"technique": tech, "output": output}
            if views is not None:     # None: the --set value
                row["views"] = views
            if model:
                row["model"] = model
            rows.append((len(rows) + 1, f"{tech} {model or ''}".strip(), row))
    return rows


def _as_jobs(jobs, base=None, allow_outside: bool = False) -> list[Job]:
    """Jobs from Job objects, rows (dicts: their paths relative to ``base`` if given, and
    then kept inside it unless ``allow_outside``) or ``render`` argument lists."""
    out, rows = [], []
    for k, j in enumerate(jobs, 1):
        if isinstance(j, Job):
            out.append(j)
        elif isinstance(j, dict):
            rows.append((k, f"job {k}", j))
        else:
            out.append(Job(k, [str(a) for a in j], f"job {k}"))
    return out + _rows_to_jobs(rows, {}, base, allow_outside)


# -- running one job (in whichever process holds the renderer) ----------------------------
def _file_key(path: str):
    """What a cached load depends on besides the name: the folder a relative name is
    read from, and the file's modification time."""
    try:
        return os.getcwd(), os.stat(path).st_mtime_ns
    except OSError:
        return os.getcwd(), None


@WeakMemo
def _mesh(spec: str, file_key=None, technique=None):
    from wgpu_tex import techniques
    from wgpu_tex.api import _mesh as load
    return load(spec, techniques.get(technique).load_model if technique else None)


@WeakMemo
def _texture(technique: str, path: str, file_key, volume_size, wrap, filter, border,
             seed=None):
    from wgpu_tex import techniques
    from wgpu_tex.api import _texture as load
    return load(techniques.get(technique), path, volume_size, seed)


def shared_inputs(args) -> argparse.Namespace:
    """``args`` with its model and texture paths replaced by objects loaded once per
    process (and per sampling setting, which make_object sets on the texture): the
    renderer then keeps one GPU texture for all the jobs that use it."""
    from wgpu_tex import techniques
    tech = techniques.get(args.technique)
    args = argparse.Namespace(**vars(args))
    if tech.compute is None:
        spec = args.model or f"builtin:{tech.default_model or 'knot'}"
        args.model = _mesh(spec, None if spec.startswith("builtin:") else _file_key(spec),
                           args.technique if tech.load_model else None)
    slot = tech.texture.dest       # as objects_from_args reads it
    path = getattr(args, slot, None)
    if isinstance(path, str):
        vs = tuple(args.volume_size) if args.volume_size else None
        border = tuple(args.border_color) if args.border_color else None
        setattr(args, slot, _texture(args.technique, path, _file_key(path), vs, args.wrap,
                                     args.filter, border, getattr(args, "seed", None)))
    return args


_render_lock = threading.Lock()    # one renderer per process; a threaded worker queues
NOT_OBJECT = ("rotate", "output", "depth", "normals", "coverage", "float_image", "camera", "ids")
# key -> (objects, warnings), bounded by the bytes of their meshes and textures (budget:
# WGPU_TEX_BATCH_CACHE, default 512 MiB; wgpu_tex.apps.object_cache)
object_cache = ByteLRU()
_objects: collections.OrderedDict = object_cache.entries


def _hashable(value):
    return tuple(map(_hashable, value)) if isinstance(value, (list, tuple)) else value


def _object_key(args) -> tuple:
    """What a job's scene object depends on: every option but the rotation and the
    outputs (scene options too: conservative), and the files its paths name."""
    items = tuple((k, _hashable(v)) for k, v in sorted(vars(args).items())
                  if k not in NOT_OBJECT and k != "func")
    files = tuple(_file_key(v) for k, v in items if k in ("model", *texture_dests())
                  and isinstance(v, str) and not v.startswith("builtin:"))
    return items + files


def job_objects(args) -> list:
    """The scene objects of ``args`` (one, or one per part of a model drawn in parts):
    made once per object key (model and texture loaded once, the warnings made then
    replayed for every job), then turned to this job's rotation. Reusing the objects
    keeps their GPU state (uniform buffer, generated geometry) across jobs; the image is
    the one new objects give."""
    from wgpu_tex.apps.options import objects_from_args
    key = _object_key(args)
    hit = object_cache.get(key)
    if hit is None:
        buf = io.StringIO()
        with contextlib.redirect_stderr(buf):
            objs = objects_from_args(shared_inputs(args), args.technique)
        hit = (objs, buf.getvalue())
        object_cache.put(key, hit, resources_of(objs))
    objs, warned = hit
    if warned:
        sys.stderr.write(warned)
    from wgpu_tex.scene.orient import compose
    for obj in objs:        # this job's rotate, after the model's up turn (--up)
        obj.rotation = compose(args.rotate, obj.pre_rotation)
    return objs


def submit_job(job: Job, write: bool = True):
    """Parse and check ``job`` and submit its frame to this process's renderer:
    (result, args, finish), ``finish`` None when the job failed (the result says why),
    else what :func:`finish_job` waits on for the pixels. Writes nothing."""
    from wgpu_tex.apps.options import scene_from_args
    from wgpu_tex.gpu.renderer import default_renderer
    t0 = time.perf_counter()
    res = Result(job.row, job.where, "failed", worker=f"{platform.node()}:{os.getpid()}")
    args = finish = None
    with _job_errors(res):
        args = parse_job(job.argv)
        res.output = args.output
        side = args.tile_side = tiles.tile_side(args)
        if side and not write:
            raise BadInputError(TILED_HERE)
        if write:       # the process that writes the outputs makes their folders
            check_writable(args)
        else:           # the driver writes them (and checked their paths): touch no file
            outputs.check_alpha(args)
            outputs.check_size(args)
        with _render_lock:
            scene = scene_from_args(args, job_objects(args))
            if side:    # drawn and written here, a band of tiles at a time
                tiles.render_png(scene, default_renderer(), args.output, side)
                finish = _tiled
            else:
                finish = outputs.render_submit(args, scene, default_renderer())
    res.seconds = time.perf_counter() - t0
    return res, args, finish


# A job over the device's 2D limit or the memory budget in one pass (or with --tile-size)
# is drawn in tiles into its PNG by the process that renders it (wgpu_tex.apps.tiles): the
# image never exists whole, so it cannot be sent back to a driver that writes.
TILED_HERE = ("this job is drawn in tiles (its --size is over the device's limit or the "
              "memory budget in one pass, or it asks for --tile-size), and a tiled image "
              "is written by the process that draws it: run the batch here, or let the "
              "dask workers write (--workers-write)")
TILED = "written in tiles"      # the "rendered" of a tiled job: its file is written


def _tiled():
    return TILED


def check_writable(args) -> None:
    """Make the folders of ``args``' outputs (a batch makes its folders) and refuse an
    output that cannot be written there (outputs.check_paths)."""
    from wgpu_tex.apps.options import check_output
    for path in (args.output, *outputs.paths(args)):
        Path(path).parent.mkdir(parents=True, exist_ok=True)
    check_output(args.output)
    outputs.check_paths(args)


def finish_job(res: Result, args, finish):
    """:func:`submit_job`'s job with its pixels read back: (result, args, rendered),
    rendered None when the job failed."""
    if finish is None:
        return res, args, None
    t0 = time.perf_counter()
    rendered = None
    with _job_errors(res):
        with _render_lock:
            rendered = finish()
    res.seconds += time.perf_counter() - t0
    return res, args, rendered


def render_job(job: Job, write: bool = True):
    """Render ``job`` with this process's renderer: (result, args, rendered), rendered
    None when the job failed (the result says why). Writes nothing."""
    return finish_job(*submit_job(job, write))


@contextlib.contextmanager
def _job_errors(res: Result):
    """A bad job's error goes into its result; nothing is raised."""
    from wgpu_tex.errors import GPUError
    try:
        yield
    except (BadInputError, GPUError) as exc:
        res.status, res.error = "failed", " ".join(f"{exc}".split())
    except Exception as exc:  # noqa: BLE001 -- a library's own error: this job only
        res.status, res.error = "failed", f"{type(exc).__name__}: {' '.join(str(exc).split())}"


def save_job(res: Result, args, rendered) -> Result:
    """Write a rendered job's outputs (atomically, as ``render`` does); ``res`` says ok,
    or why the write failed."""
    t0 = time.perf_counter()
    res.status = "ok"
    if rendered is TILED:
        return res
    with _job_errors(res):
        outputs.save_all(args, rendered, save_image)
    res.seconds += time.perf_counter() - t0
    return res


def run_job(job: Job, write: bool = True) -> Result:
    """Render ``job`` with this process's renderer; write its outputs (``write``) or send
    them back in the result (``image``: an outputs.Rendered holding the image and the
    arrays of the extra outputs the job asks for). Never raises for a bad job: the
    result says why."""
    res, args, rendered = render_job(job, write)
    if rendered is None:
        return res
    if write:
        return save_job(res, args, rendered)
    res.status, res.image = "ok", _sendable(args, rendered)
    return res


def _sendable(args, rendered):
    """What the driver needs to write ``rendered``'s files: the image and the arrays the
    job's extra outputs are made from (not the renderer's plan, nor unasked arrays)."""
    import dataclasses
    keep = {name for dest, name in outputs.OUTPUT_OF.items() if getattr(args, dest, None)}
    return dataclasses.replace(rendered, plan=None,     # every other field (the camera) kept
                               got={k: v for k, v in rendered.got.items() if k in keep})


IN_FLIGHT = 2    # jobs submitted to the GPU before the oldest one's pixels are read


def render_each(jobs, depth: int | None = None):
    """(result, its write or None) of each job rendered here, for :func:`write_behind`,
    in order. Up to ``depth`` (default :data:`IN_FLIGHT`) frames are in flight: job k+1
    is encoded and submitted before job k's pixels are read back."""
    depth = max(1, IN_FLIGHT if depth is None else depth)
    inflight = collections.deque()
    for job in jobs:
        inflight.append(submit_job(job))
        while len(inflight) >= depth:
            yield _with_write(*finish_job(*inflight.popleft()))
    while inflight:
        yield _with_write(*finish_job(*inflight.popleft()))


def _with_write(res: Result, args, rendered):
    return res, (None if rendered is None else functools.partial(save_job, res, args, rendered))


def write_behind(items, threads: int = 1):
    """``items``: (result, write) pairs, ``write`` None or a callable returning the result
    once the job's files are written. The writes run on ``threads`` writer threads while
    the next items are made (at most two per thread waiting); yields each result after
    its write, in the order of ``items``."""
    from concurrent.futures import ThreadPoolExecutor
    waiting, pending = collections.deque(), 2 * threads
    with ThreadPoolExecutor(threads, thread_name_prefix="batch-writer") as writer:
        for res, write in items:
            if write is None:
                yield res
            else:
                waiting.append(writer.submit(write))
            while waiting and (waiting[0].done() or len(waiting) > pending):
                yield waiting.popleft().result()
        while waiting:
            yield waiting.popleft().result()


# -- executors ----------------------------------------------------------------------------
ALL_ADAPTERS = "all"     # --adapter all: worker i gets adapter i mod (adapters on its host)


def check_adapter(value):
    """``--adapter``: None, N (an index into ``wgpu-tex info``'s list) or ``all``."""
    if value is None:
        return None
    text = str(value).strip().lower()
    if text == ALL_ADAPTERS:
        return ALL_ADAPTERS
    if not (text.isdigit() and len(text) <= 6):
        raise Refusal(f"--adapter takes N (0, 1, ...: the adapters 'wgpu-tex info' lists, "
                      f"from 0) or {ALL_ADAPTERS}, got {_short(value, 40)}")
    return int(text)


def check_resources(value) -> dict | None:
    """``--resources GPU=1[,NAME=AMOUNT...]`` (or a dict) as {name: amount}."""
    if value is None or isinstance(value, dict):
        items = list((value or {}).items())
    else:
        items = []
        for part in str(value).replace(",", " ").split():
            name, sep, amount = part.partition("=")
            items.append((name, amount if sep else None))
    out = {}
    for name, amount in items:
        try:
            number = float(amount)
        except (TypeError, ValueError):
            number = -1.0
        if not str(name).strip() or not 0 < number < 1e9:
            raise Refusal(f"--resources takes NAME=AMOUNT (e.g. GPU=1), AMOUNT above 0, got "
                          f"{_short(value, 60)}")
        out[str(name).strip()] = number
    return out or None


def adapter_env(adapter, i: int = 0) -> str | None:
    """The ``WGPU_TEX_ADAPTER`` value for worker ``i`` (0-based, per host) of ``adapter``
    (check_adapter's): ``index:N``, for ``all`` ``index:(i mod adapters here)``."""
    from wgpu_tex.gpu.device import INDEX_PREFIX, list_adapters
    if adapter is None:
        return None
    if adapter == ALL_ADAPTERS:
        adapter = i % max(1, len(list_adapters()))
    return f"{INDEX_PREFIX}{adapter}"


def use_adapter(adapter, i: int = 0) -> str:
    """Select ``adapter`` for this process's device (before its first render): sets
    ``WGPU_TEX_ADAPTER``. Returns a warning ("" if none) when this process's device exists
    already, chosen otherwise: it keeps that device."""
    from wgpu_tex.gpu import device
    value = adapter_env(adapter, i)
    if value is None:
        return ""
    gpu = device._gpu
    if gpu is not None and gpu.wanted.strip().lower() != value:
        return (f"{platform.node()}:{os.getpid()} has its device already ({gpu.name}, "
                f"chosen by {device.ADAPTER_ENV}={gpu.wanted!r}): --adapter comes too late "
                "for it")
    os.environ[device.ADAPTER_ENV] = value
    return ""


def _local(jobs, workers: int, adapter=None):
    if workers <= 1:
        from wgpu_tex.gpu import device
        before = os.environ.get(device.ADAPTER_ENV)
        warning = use_adapter(adapter)
        if warning:
            raise BadInputError(warning)
        try:
            yield from write_behind(render_each(jobs))
        finally:                 # the device stays as chosen; the variable as it was
            if adapter is not None:
                if before is None:
                    os.environ.pop(device.ADAPTER_ENV, None)
                else:
                    os.environ[device.ADAPTER_ENV] = before
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(workers, mp_context=ctx, initializer=_worker_init,
                               initargs=(os.getpid(), adapter, ctx.Value("i", 0)))
    try:
        futures = {pool.submit(run_job, job): job for job in jobs}
        for fut in as_completed(futures):
            yield _collect(fut, futures[fut])
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _worker_init(parent: int | None = None, adapter=None, counter=None):
    """Ctrl-C is the driver's: it stops handing out jobs, a worker finishes the one it has.
    A worker dies with its driver (``kill -9`` of the driver leaves none running).
    ``adapter`` (--adapter): this worker's device, ``all``: the i-th worker started
    (``counter``, shared) gets adapter i mod the adapter count."""
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent)
    if adapter is not None:
        i = 0
        if counter is not None:
            with counter.get_lock():
                i, counter.value = counter.value, counter.value + 1
        use_adapter(adapter, i)


PARENT_POLL_SECONDS = 0.5


def die_with_parent(parent: int | None = None) -> None:
    """Make this process end when its parent ``parent`` (default: the current one) does:
    on Linux the kernel sends SIGKILL (prctl PR_SET_PDEATHSIG; note: it fires when the
    parent *thread* that started this process ends, the thread that first iterates a
    ``--jobs`` batch), and everywhere a daemon thread polls the parent pid every
    :data:`PARENT_POLL_SECONDS` and exits when it changes (re-parented: the parent is
    gone)."""
    import signal
    if parent is None:
        parent = os.getppid()
    if sys.platform.startswith("linux"):
        with contextlib.suppress(Exception):     # no libc, no prctl: the thread still watches
            import ctypes
            libc = ctypes.CDLL(None, use_errno=True)
            PR_SET_PDEATHSIG = 1
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    if os.getppid() != parent:       # it died before the prctl took effect
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True,
                     name="batch-parent-watch").start()


def _watch_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_SECONDS)
    os._exit(1)


def _collect(fut, job: Job) -> Result:
    try:
        return fut.result()
    except Exception as exc:  # the worker died (a crash in the driver of the GPU, ...)
        return Result(job.row, job.where, "failed",
                      error=f"worker lost: {type(exc).__name__}: {exc}")


IN_FLIGHT_PER_THREAD = 2   # dask: jobs submitted per worker thread, at most


def _dask(jobs, workers: int, address: str | None, workers_write: bool = False,
          adapter=None, resources: dict | None = None, in_flight: int | None = None):
    """Run ``jobs`` on a dask cluster, streaming: at most ``in_flight`` (default
    :data:`IN_FLIGHT_PER_THREAD` x the workers' threads) futures exist at any time, the
    next job submitted as one completes and each future released once its result is
    here, so the workers hold a bounded number of results however long the batch. The
    files a job names are made absolute here; unless ``workers_write`` the workers send
    every output back (image and extra arrays) and this process writes them."""
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise BadInputError("--executor dask needs dask distributed: "
                            "pip install 'wgpu-tex[cluster]'") from None
    cluster = None
    if address is None:   # a cluster on this machine, loopback only
        cluster = LocalCluster(n_workers=max(1, workers), threads_per_worker=1,
                               processes=True, host="127.0.0.1", dashboard_address=None,
                               **({"resources": resources} if resources else {}))
        address = cluster.scheduler_address
    try:
        try:
            client = Client(address, timeout=DASK_CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise BadInputError(f"cannot reach the dask scheduler at {address!r} within "
                                f"{DASK_CONNECT_TIMEOUT} s: {' '.join(str(exc).split())}") from None
        with client:
            threads = _dask_workers(client, address, resources)
            if adapter is not None:
                _dask_adapters(client, adapter)
            limit = max(1, in_flight or IN_FLIGHT_PER_THREAD * max(1, threads))
            todo, running, done = iter(jobs), {}, as_completed()
            options = {"pure": False, **({"resources": resources} if resources else {})}

            def submit_next() -> None:
                for job in todo:
                    if not workers_write:        # the driver writes: checked, folders made
                        failed = _driver_checks(job)
                        if failed is not None:
                            done_early.append(failed)
                            continue
                    fut = client.submit(_dask_job, _absolute(job), workers_write, **options)
                    running[fut.key] = job
                    done.add(fut)
                    return

            done_early: list[Result] = []
            for _ in range(limit):
                submit_next()

            def sent():
                while done_early:
                    yield done_early.pop(0), None
                for fut in done:
                    job = running.pop(fut.key)
                    res = _collect(fut, job)
                    fut.release()     # the worker forgets the result
                    del fut
                    submit_next()
                    while done_early:
                        yield done_early.pop(0), None
                    yield res, job
            yield from write_behind(    # the driver's PNG encoding is what all workers wait on
                ((res, None if res.image is None else functools.partial(_save_sent, res, job))
                 for res, job in sent()), threads=min(4, os.cpu_count() or 1))
    finally:
        if cluster is not None:
            cluster.close()


def _dask_workers(client, address, resources) -> int:
    """The threads of the cluster's workers (those offering ``resources`` when given);
    none offering them is a one-line error (the jobs would wait for ever)."""
    info = client.scheduler_info(n_workers=-1).get("workers", {})
    if resources:
        fit = {a: w for a, w in info.items()
               if all(w.get("resources", {}).get(k, 0) >= v for k, v in resources.items())}
        if not fit:
            want = ",".join(f"{k}={v:g}" for k, v in resources.items())
            raise BadInputError(f"no worker of the dask scheduler at {address!r} offers "
                                f"--resources {want} ({len(info)} worker(s)): start workers "
                                f"with 'dask worker {address} --nthreads 1 --resources {want}'")
        info = fit
    return sum(int(w.get("nthreads", 1)) for w in info.values())


def _dask_adapters(client, adapter) -> None:
    """``--adapter`` on each dask worker before its first job: N for all, or ``all``: the
    i-th worker on a host (by address) gets adapter i mod that host's adapter count."""
    hosts = collections.defaultdict(list)
    for addr in sorted(client.nthreads()):
        hosts[addr.rsplit(":", 1)[0]].append(addr)
    for addrs in hosts.values():
        for i, addr in enumerate(addrs):
            warning = client.run(use_adapter, adapter, i, workers=[addr]).get(addr)
            if warning:
                print(f"wgpu-tex batch: worker {addr}: {warning}", file=sys.stderr)


def _worker_name() -> str:
    """This dask worker as a message names it: its address and host name."""
    try:
        from distributed import get_worker
        address = get_worker().address
    except Exception:   # noqa: BLE001 -- not in a worker (a test calling it directly)
        address = f"pid {os.getpid()}"
    return f"{address} ({platform.node()})"


def _input_dests() -> list[str]:
    actions = render_parser()._option_string_actions
    return list(dict.fromkeys(actions[f].dest for f in path_options() if f in actions
                              and actions[f].dest not in OUTPUT_DESTS))


def _absolute(job: Job) -> Job:
    """``job`` with every file it names (model, textures, a technique's path options,
    outputs) as an absolute path of this process's folder, so a worker started in another
    folder reads the same files: each relative one is given again, absolute, at the end of
    the arguments (the last value wins)."""
    try:
        args = parse_job(job.argv)
    except BadInputError:
        return job                        # fails on the worker the same way
    actions, extra = render_parser()._option_string_actions, []
    for flag in path_options():
        action = actions.get(flag)
        value = getattr(args, action.dest, None) if action is not None else None
        if (not isinstance(value, str) or not value or value == "-" or action.nargs not in
                (None, "?") or value.startswith("builtin:")):
            continue
        path = os.path.expanduser(value)
        if not os.path.isabs(path):
            long = next((o for o in action.option_strings if o.startswith("--")), flag)
            extra.append(f"{long}={os.path.abspath(path)}")
    return Job(job.row, [*job.argv, *extra], job.where, job.error) if extra else \
        Job(job.row, job.argv, job.where, job.error)


def _driver_checks(job: Job) -> Result | None:
    """The driver writes this job's outputs: make their folders here and refuse, before
    the job is sent, one that cannot be written (the job's failed result)."""
    res = Result(job.row, job.where, "failed", worker=f"{platform.node()}:{os.getpid()}")
    with _job_errors(res):
        args = job.args if job.args is not None else parse_job(job.argv)
        res.output = args.output
        if tiles.tile_side(args):
            raise BadInputError(TILED_HERE)
        check_writable(args)
        return None
    return res


def _dask_job(job: Job, write: bool = False) -> Result:
    """A dask worker's job: its input files checked first (a file this worker cannot see
    fails the job naming the worker and the path), then :func:`run_job`."""
    name = _worker_name()
    with contextlib.suppress(BadInputError):
        args = parse_job(job.argv)
        for dest in _input_dests():
            path = getattr(args, dest, None)
            if (isinstance(path, str) and path and not path.startswith("builtin:")
                    and not os.path.exists(path)):
                return Result(job.row, job.where, "failed", args.output,
                              f"worker {name} cannot see {path}: no such file (a cluster's "
                              "workers need the input files at the driver's absolute paths: "
                              "a shared folder, or copies at the same paths)", worker=name)
    res = run_job(job, write)
    res.worker = name
    return res


def _save_sent(res: Result, job: Job) -> Result:
    """The driver writes the outputs a worker sent back (the image and every extra
    output, all or nothing, as a local job's): no shared folder needed."""
    rendered, res.image = res.image, None
    args = job.args if job.args is not None else parse_job(job.argv)
    return save_job(res, args, rendered)


def plan(jobs: list[Job], force: bool) -> tuple[list[Job], list[Result]]:
    """Jobs to run, and the results known before rendering: rows that do not parse, the
    same output twice, outputs that exist (skipped unless ``force``)."""
    todo, known, owners, folders = [], [], {}, set()
    for job in jobs:
        if job.error is None:
            try:
                parsed = job.args if job.args is not None else parse_job(job.argv)
                output, extra = parsed.output, outputs.paths(parsed)
            except BadInputError as exc:
                job.error = " ".join(str(exc).split())
        if job.error is not None:
            known.append(Result(job.row, job.where, "failed", error=job.error))
            continue
        key = os.path.abspath(output)
        if key in owners:
            known.append(Result(job.row, job.where, "failed", output,
                                f"output {output} is also written by {owners[key]}"))
            continue
        owners[key] = job.where
        folders.update(Path(os.path.abspath(p)).parent for p in (key, *extra))
        if not force and all(os.path.exists(p) for p in (key, *extra)):
            known.append(Result(job.row, job.where, "skipped", output))
        else:
            todo.append(job)
    for folder in folders:                         # left by a run that was killed
        remove_stale_temporaries(folder)
    return todo, known


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    if os.name == "posix":
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        except OSError:             # EPERM: someone else's, alive
            return True
        return not _zombie(pid)
    try:
        import psutil
    except ImportError:
        return True                 # unknown: only the age makes it stale
    return psutil.pid_exists(pid)


def _zombie(pid: int) -> bool:
    """A process that has ended but is not yet reaped (Linux /proc; elsewhere False):
    it writes nothing more."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as f:
            return f.read().rsplit(b")", 1)[1].split()[0] == b"Z"
    except (OSError, IndexError):
        return False


def is_stale_temporary(path, now: float | None = None) -> bool:
    """``path`` is one of io.atomic's own temporaries or probes (its exact name pattern,
    a regular file) whose writer is gone: made on this host by a process no longer
    running, or older than :data:`STALE_SECONDS` (another host's, or a reused pid)."""
    path = Path(path)
    owner = temp_owner(path.name)
    if owner is None:
        return False
    try:
        st = os.lstat(path)
    except OSError:
        return False
    if not stat.S_ISREG(st.st_mode):
        return False
    host, pid = owner
    if host == host_tag() and not _pid_alive(pid):
        return True
    return (time.time() if now is None else now) - st.st_mtime > STALE_SECONDS


def remove_stale_temporaries(folder) -> list[Path]:
    """Remove from ``folder`` the stale temporaries io.atomic left (a killed writer) and
    nothing else: no other name, no live writer's file. Returns what was removed."""
    removed = []
    for pattern in TEMP_GLOBS:
        try:
            found = list(Path(folder).glob(pattern))
        except OSError:
            continue
        for path in found:
            if is_stale_temporary(path):
                with contextlib.suppress(OSError):
                    path.unlink()
                    removed.append(path)
    return removed


def batch(jobs, executor: str = "local", *, workers: int = 1, address: str | None = None,
          force: bool = False, workers_write: bool = False, base=None,
          allow_outside: bool = False, adapter=None, resources=None,
          in_flight: int | None = None):
    """Render ``jobs`` (rows as dicts, ``render`` argument lists, or :class:`Job`) and
    yield a :class:`Result` for each as it finishes: first the ones known without
    rendering (failed rows, skipped outputs), then the renders in completion order.
    ``workers_write`` (dask): each worker writes its outputs (a folder they all share)
    instead of sending the image back to be written here. ``base``: the folder the
    files named in dict rows are relative to (as a manifest's folder; default: the
    current folder) and must write inside unless ``allow_outside``. ``workers``: 1 to
    :data:`MAX_JOBS`. ``adapter``: N (``WGPU_TEX_ADAPTER=index:N`` for every process that
    renders) or ``"all"`` (worker i: adapter i mod the count on its host). ``resources``
    (dask): e.g. ``{"GPU": 1}``, each job submitted needing them. ``in_flight`` (dask):
    the most jobs submitted at once (default: 2 per worker thread)."""
    if executor not in EXECUTORS:
        raise BadInputError(f"executor must be one of {', '.join(EXECUTORS)}, not {executor!r}")
    check_jobs(workers)
    adapter, resources = check_adapter(adapter), check_resources(resources)
    if resources and executor != "dask":
        raise Refusal("--resources is for --executor dask (dask worker resources)")
    todo, known = plan(_as_jobs(jobs, base, allow_outside), force)
    yield from known
    if not todo:
        return
    yield from (_local(todo, workers, adapter) if executor == "local"
                else _dask(todo, workers, address, workers_write, adapter, resources,
                           in_flight))


# -- the command --------------------------------------------------------------------------
def _defaults(settings) -> dict:
    out = {}
    for item in settings or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise BadInputError(f"--set takes COLUMN=VALUE, got {item!r}")
        out[key.strip()] = value
    return out


def collect_jobs(args) -> list[Job]:
    from wgpu_tex.apps.options import technique_names
    TECHNIQUES = technique_names()
    techs = [i for i in args.items if i in TECHNIQUES]
    others = [i for i in args.items if i not in TECHNIQUES]
    defaults = _defaults(args.set)
    if others:
        if techs or len(others) > 1 or args.models:
            raise BadInputError("give one manifest file, or techniques with --models/--views")
        return _rows_to_jobs(read_manifest(others[0]), defaults, Path(others[0]).parent,
                             getattr(args, "allow_outside", False))
    if not techs:
        raise BadInputError(f"nothing to render: give a manifest or techniques ({', '.join(TECHNIQUES)})")
    if not args.output:
        raise BadInputError("the shorthand needs -o, e.g. 'out/{model}_{technique}_{view}.png'")
    views = args.views           # --views, else a --set views=..., else one view
    if views is None and "views" not in defaults:
        views = "1"
    if views is not None:
        view_spec(views, what="--views")
    check_template(args.output, "-o")
    return _rows_to_jobs(shorthand_rows(techs, args.models, views, args.output), defaults)


def summary(counts: dict, total: int, seconds: float, failures: list[Result]) -> dict:
    """The batch's outcome as ``--json`` prints it: the counts, each failure with its row
    and reason, the seconds taken and the render rate."""
    return {"total": total, "rendered": counts["ok"], "skipped": counts["skipped"],
            "failed": counts["failed"], "seconds": round(seconds, 3),
            "images_per_second": round(counts["ok"] / seconds, 3) if seconds > 0 else 0.0,
            "failures": [{"row": r.row, "where": r.where, "output": r.output,
                          "reason": r.error} for r in failures]}


def cmd_batch(args):
    from tqdm import tqdm
    from wgpu_tex.apps import heap, options
    heap.many_jobs()                  # job after job: glibc's settled policy (apps/heap.py)
    check_jobs(args.jobs)             # every refusal before any job runs
    check_adapter(args.adapter)
    if check_resources(args.resources) and args.executor != "dask":
        raise Refusal("--resources is for --executor dask (dask worker resources)")
    jobs = collect_jobs(args)
    from wgpu_tex.apps.transforms import BatchTransforms   # --transforms: refused before any job runs
    frames = (BatchTransforms.for_jobs(jobs, args.transforms, parse_job, job_objects)
              if args.transforms else None)
    counts = {"ok": 0, "skipped": 0, "failed": 0}
    failures = []
    t0 = time.perf_counter()
    quiet = getattr(args, "quiet", False) or options.QUIET    # -q here or before the command
    # the bar on a terminal only (a log gets the failure lines and the summary)
    bar = tqdm(total=len(jobs), desc="batch", unit="img", disable=True if quiet else None,
               file=sys.stderr, dynamic_ncols=True)
    with bar:
        for res in batch(jobs, args.executor, workers=args.jobs, address=args.address,
                         force=args.force, workers_write=args.workers_write,
                         adapter=args.adapter, resources=args.resources):
            counts[res.status] += 1
            if frames is not None:
                frames.add(res)
            if res.status == "failed":
                failures.append(res)
                bar.write(f"wgpu-tex batch: {res.where}: {res.error}", file=sys.stderr)
            if res.status == "skipped":   # the bar's images/s and ETA count renders only
                bar.total -= 1
                bar.refresh()
            else:
                bar.update(1)
            bar.set_postfix(failed=counts["failed"], skipped=counts["skipped"], refresh=False)
    if frames is not None:
        frames.write()                # transforms.json of the images that exist
    secs = time.perf_counter() - t0
    rate = counts["ok"] / secs if secs > 0 else 0.0
    if getattr(args, "json", False):
        print(json.dumps(summary(counts, len(jobs), secs, failures), indent=1))
    else:
        print(f"batch: {counts['ok']} rendered, {counts['skipped']} skipped (output exists), "
              f"{counts['failed']} failed, {secs:.1f} s, {rate:.2f} images/s")
    if counts["failed"]:
        print(f"wgpu-tex batch: {counts['failed']} of {len(jobs)} jobs failed", file=sys.stderr)
        raise SystemExit(1)


def add_commands(sub, add_common, add_technique_options):
    b = sub.add_parser(
        "batch", help="render many jobs (a manifest, or techniques x models x views) in one run",
        description="Render many images with one device and one renderer. ITEMS is a CSV or "
                    "JSON-lines manifest (one job per row: column 'technique', and any "
                    "render option as a column, e.g. model, texture, rotate, size, output, "
                    "no_light; 'views' N renders N turns about y, the model's up axis "
                    "with --up; sphere:N, hemisphere:N or random:N sample cameras, see "
                    "--views), or techniques, with "
                    "--models and --views. Outputs that exist are skipped; exit status 1 "
                    "when a job failed.")
    b.add_argument("items", nargs="+", metavar="ITEMS", help="a manifest, or techniques")
    b.add_argument("--models", nargs="+", metavar="GLOB", help="shorthand: mesh files (globs)")
    b.add_argument("--views", default=None, metavar="SPEC",
                   help=f"shorthand: views per model (counts 1 to {MAX_VIEWS}): N turns about "
                        "the up axis (default 1); sphere:N or hemisphere:N cameras spread "
                        "evenly (Fibonacci); random:N[:seed=S][:distance=A..B][:hemisphere] "
                        "seeded random cameras; sphere/hemisphere take :distance=D")
    b.add_argument("-o", "--output",
                   help="shorthand: output name with {model} {technique} {view} {row} "
                        f"(formats like {{view:03d}}, width at most {MAX_WIDTH})")
    b.add_argument("--set", action="append", metavar="COLUMN=VALUE",
                   help="a column for every row, e.g. --set size=256 --set no_light=1 "
                        "(a row's own value wins); repeatable")
    b.add_argument("--force", action="store_true", help="render even when the output exists")
    b.add_argument("--jobs", type=int, default=1, metavar="N",
                   help="worker processes, each with its own device (local), or local "
                        f"cluster workers (dask without --address); 1 to {MAX_JOBS}, default 1")
    b.add_argument("--executor", choices=EXECUTORS, default="local",
                   help="local (default) or dask (pip install 'wgpu-tex[cluster]')")
    b.add_argument("--address", metavar="tcp://HOST:PORT",
                   help="dask: the scheduler to use (default: start a local cluster); "
                        f"given up after {DASK_CONNECT_TIMEOUT} s without an answer")
    b.add_argument("--allow-outside", action="store_true",
                   help="let a manifest's rows write outside the manifest's folder "
                        "('..', absolute or '~' output paths); refused otherwise")
    b.add_argument("--workers-write", action="store_true",
                   help="dask: workers write the outputs into a folder they all share "
                        "(default: images are sent back and written here)")
    b.add_argument("--adapter", metavar="N|all",
                   help="the adapter each rendering process uses: N, from 0, as 'wgpu-tex "
                        "info' lists them (sets WGPU_TEX_ADAPTER=index:N), or all: worker i "
                        "(--jobs, or dask workers on one host) gets adapter i mod the count")
    b.add_argument("--resources", metavar="NAME=N[,...]",
                   help="dask: each job needs these worker resources, e.g. GPU=1 with "
                        "workers started '--nthreads 1 --resources GPU=1': one job per GPU")
    b.add_argument("--json", action="store_true",
                   help="print the summary as one JSON document on stdout: the counts, "
                        "each failure's row and reason, the seconds")
    b.add_argument("--transforms", metavar="FILE.json", default=None,
                   help="write one transforms.json (nerfstudio, instant-ngp) of the images "
                        "rendered or skipped: their shared intrinsics and each camera-to-"
                        "world pose (OpenGL axes) in the model file's own frame; rows of "
                        "one model and one size")
    b.set_defaults(func=cmd_batch)
