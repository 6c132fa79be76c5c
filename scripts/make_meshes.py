"""Make the shipped keyframe meshes in config/meshes/ (run from the repo root).

Three topologies, each of about the default body's volume (0.01 m^3, 10k
particles at 1 cm): a five-pointed star prism (non-convex, genus 0), a torus
(genus 1) and a capsule (convex). All watertight, in metres, centred."""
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
    }
    for name, mesh in meshes.items():
        path = os.path.join(OUT, name)
        scaled(mesh).export(path)
        print(f'{path}: {len(mesh.faces)} faces, extents {np.round(mesh.extents, 3).tolist()} m')


if __name__ == '__main__':
    sys.exit(main())
