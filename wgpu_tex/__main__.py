from wgpu_tex.apps.cli import run

run()
