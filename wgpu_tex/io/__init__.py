"""File input/output: meshes (.t, trimesh formats), images (own PPM/PGM, imageio), raw volumes."""
from .images import load_image, read_ppm, save_image, write_ppm
from .meshes import load_mesh, read_t, save_mesh, write_t
from .volumes import load_volume, save_volume

__all__ = [
    "load_mesh", "save_mesh", "read_t", "write_t",
    "load_image", "save_image", "read_ppm", "write_ppm",
    "load_volume", "save_volume",
]
