"""Generated meshes with known up axes (for --up auto)."""
import numpy as np
import trimesh


def _ellipsoid(centre, radii, sub=3):
    m = trimesh.creation.icosphere(subdivisions=sub)
    m.vertices = m.vertices * np.asarray(radii) + np.asarray(centre)
    return m


def _cyl(centre, radius, height, cap=True, sections=24):
    m = trimesh.creation.cylinder(radius=radius, height=height, sections=sections)
    m.vertices = m.vertices + np.asarray(centre)
    return m


def horse(hooves="flat"):
    """z-up: body along x, four legs down to z = 0, head up at +x."""
    parts = [_ellipsoid((0, 0, 1.05), (0.75, 0.25, 0.28))]
    for x in (-0.5, 0.5):
        for y in (-0.14, 0.14):
            if hooves == "flat":
                parts.append(_cyl((x, y, 0.45), 0.06, 0.9))
            else:   # rounded hooves: a capsule
                c = trimesh.creation.capsule(height=0.8, radius=0.06)
                c.vertices = c.vertices + (x, y, 0.06 + 0.4)
                parts.append(c)
    parts.append(_ellipsoid((0.85, 0, 1.45), (0.12, 0.1, 0.35)))      # neck
    parts.append(_ellipsoid((1.0, 0, 1.75), (0.25, 0.09, 0.1)))       # head
    parts.append(_ellipsoid((-0.85, 0, 0.9), (0.06, 0.05, 0.3)))      # tail
    m = trimesh.util.concatenate(parts)
    return m.vertices, m.faces


def bust():
    """z-up: pedestal on z = 0, chest, neck, head; taller than wide."""
    parts = [_cyl((0, 0, 0.12), 0.3, 0.24, sections=48),
             _ellipsoid((0, 0, 0.5), (0.45, 0.25, 0.3)),
             _cyl((0, 0, 0.85), 0.1, 0.3),
             _ellipsoid((0, 0.02, 1.22), (0.2, 0.22, 0.28))]
    m = trimesh.util.concatenate(parts)
    return m.vertices, m.faces


def vase(mouth=0.28, sections=64):
    """z-up: a surface of revolution, flat closed foot at z = 0, open mouth at the top."""
    zs = np.linspace(0, 1, 41)
    prof = np.interp(zs, [0, 0.05, 0.4, 0.85, 1.0], [0.3, 0.32, 0.5, 0.2, mouth])
    th = np.linspace(0, 2 * np.pi, sections, endpoint=False)
    V = [(r * np.cos(t), r * np.sin(t), z) for z, r in zip(zs, prof) for t in th]
    F = []
    n = sections
    for i in range(len(zs) - 1):
        for j in range(n):
            a, b = i * n + j, i * n + (j + 1) % n
            c, d = a + n, b + n
            F += [(a, b, d), (a, d, c)]
    centre = len(V)
    V.append((0, 0, 0))
    F += [(centre, (j + 1) % n, j) for j in range(n)]
    return np.array(V, float), np.array(F)


def rotate(verts, R):
    return np.asarray(verts) @ np.asarray(R).T


X_UP_TO_Z = None
Y_TO_Z = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)   # Rx(90): +y -> +z
