"""``wgpu-tex batch --transforms FILE``: one transforms.json for a batch's images, in the
layout nerfstudio and instant-ngp read, from each job's camera
(:func:`wgpu_tex.scene.poses.camera_of`, written by :func:`~wgpu_tex.scene.poses.write_transforms`)."""
from __future__ import annotations

import contextlib
import io
import os
from pathlib import Path

from wgpu_tex.apps.options import say, scene_from_args
from wgpu_tex.errors import BadInputError
from wgpu_tex.io.atomic import check_output_path
from wgpu_tex.scene.poses import camera_of, transforms, write_transforms


class BatchTransforms:
    """``wgpu-tex batch --transforms FILE``: the camera of every job, worked out before
    any job runs (:meth:`for_jobs`: the rows must show one model at one size, refused in
    one line otherwise), then (:meth:`add`) the results as they come; :meth:`write`
    writes the jobs that rendered or were skipped (their image exists) in job order."""

    def __init__(self, path, cameras: dict, order: list):
        self.path, self.cameras, self.order, self.done = path, cameras, order, set()

    @classmethod
    def for_jobs(cls, jobs, path, parse_job, job_objects) -> "BatchTransforms":
        """``parse_job(argv)`` and ``job_objects(args)``: the batch's own (so that this
        module does not import the batch)."""
        Path(os.path.abspath(path)).parent.mkdir(parents=True, exist_ok=True)  # as a batch's outputs
        check_output_path(path, (".json",), "--transforms")
        cameras, order, models, sizes = {}, [], {}, {}
        for job in jobs:
            if job.error is not None:
                continue
            try:
                args = job.args if job.args is not None else parse_job(job.argv)
            except BadInputError:
                continue                     # the row fails in the batch: not a frame
            model = ("builtin" if args.model is None else
                     args.model if str(args.model).startswith("builtin:")
                     else os.path.realpath(args.model))
            model_key = (model, args.technique if args.model is None else "")
            for seen, key, what in ((models, model_key, "model"),
                                    (sizes, tuple(args.size), "size")):
                seen.setdefault(key, job.where)
                if len(seen) > 1:
                    raise BadInputError(f"--transforms: {job.where} has another {what} than "
                                        f"{next(iter(seen.values()))}: one transforms.json "
                                        "is for rows of one model and one size")
            key = os.path.abspath(args.output)
            if key == os.path.abspath(path):
                raise BadInputError(f"--transforms and {job.where}'s output name the same "
                                    "file", path)
            if key in cameras:
                continue
            with contextlib.redirect_stderr(io.StringIO()):   # the job says its warnings
                scene = scene_from_args(args, job_objects(args))
            cameras[key] = (args.output, camera_of(scene))
            order.append(key)
        if cameras:
            transforms(list(cameras.values()), Path(os.path.abspath(path)).parent)  # refusals
        return cls(path, cameras, order)

    def add(self, res) -> None:
        if res.status in ("ok", "skipped") and res.output:
            self.done.add(os.path.abspath(res.output))

    def write(self):
        """Write the transforms.json of the jobs added as done; None when none was."""
        frames = [self.cameras[k] for k in self.order if k in self.done]
        if not frames:
            return None
        doc = write_transforms(self.path, frames)
        say(f"wrote {self.path} ({len(frames)} frames)")
        return doc
