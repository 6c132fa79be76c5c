"""Make the shipped keyframe meshes in config/meshes/ (run from the repo root).

Each of about the default body's volume (0.01 m^3, 10k particles at 1 cm): a
five-pointed star prism (non-convex, genus 0), a torus (genus 1), a capsule
(convex) and the letter E as a slab (thin parts: strokes six spacings
wide, no symmetry, so a turn of it shows). All watertight, in metres,
centred."""
import os
import sys

import numpy as np
import trimesh

OUT = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config', 'meshes')
VOLUME = 0.01


def star_prism(points=5, outer=1.0, inner=0.45, height=0.5):
    angles = np.pi / 2 + np.arange(2 * points) * np.pi / points
    radii = np.where(np.arange(2 * points) % 2 == 0, outer, inner)
    rim = np.stack([radii * np.cos(angles), radii * np.sin(angles)], axis=1)
    verts = np.vstack([[0.0, 0.0], rim])
    faces = [[0, 1 + k, 1 + (k + 1) % (2 * points)] for k in range(2 * points)]
    return trimesh.creation.extrude_triangulation(verts, np.array(faces), height)


def letter_e(width=0.6, height=1.0, stroke=0.1, thickness=0.2):
    """The letter E, lying flat: its outline in x-y (height along y), extruded along z. Triangulated by
    hand (a fan over the convex spine, two triangles per arm), so no polygon library is needed."""
    w, h, t = width, height, stroke
    lo, hi = (h - t) / 2, (h + t) / 2
    verts = np.array([[0, 0], [t, 0], [w, 0], [w, t], [t, t], [t, lo], [0.8 * w, lo], [0.8 * w, hi], [t, hi],
                      [t, h - t], [w, h - t], [w, h], [t, h], [0, h]])
    spine = [0, 1, 4, 5, 8, 9, 12, 13]  # convex, counter-clockwise
    fan = [[spine[0], spine[k], spine[k + 1]] for k in range(1, len(spine) - 1)]
    arms = [[1, 2, 3], [1, 3, 4], [5, 6, 7], [5, 7, 8], [9, 10, 11], [9, 11, 12]]
    return trimesh.creation.extrude_triangulation(verts, np.array(fan + arms), thickness)


def scaled(mesh, volume=VOLUME):
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    mesh.apply_scale((volume / mesh.volume) ** (1.0 / 3.0))
    assert mesh.is_watertight and abs(mesh.volume - volume) < 1e-6 * volume
    return mesh


def main():
    os.makedirs(OUT, exist_ok=True)
    meshes = {
        'star.stl': star_prism(),
        'torus.stl': trimesh.creation.torus(major_radius=1.0, minor_radius=0.4, major_sections=48,
                                            minor_sections=24),
        'capsule.stl': trimesh.creation.capsule(height=2.0, radius=0.6, count=[24, 24]),
        'letter_e.stl': letter_e(),
    }
    for name, mesh in meshes.items():
        path = os.path.join(OUT, name)
        scaled(mesh).export(path)
        print(f'{path}: {len(mesh.faces)} faces, extents {np.round(mesh.extents, 3).tolist()} m')


if __name__ == '__main__':
    sys.exit(main())
