"""File input/output: meshes (.t, trimesh formats), images (own PPM/PGM, imageio), raw volumes."""
from wgpu_tex.io.images import load_image, read_ppm, save_image, write_ppm
from wgpu_tex.io.meshes import load_mesh, read_t, save_mesh, write_t
from wgpu_tex.io.volumes import load_volume, save_volume

__all__ = [
    "load_mesh", "save_mesh", "read_t", "write_t",
    "load_image", "save_image", "read_ppm", "write_ppm",
    "load_volume", "save_volume",
]
