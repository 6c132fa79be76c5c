"""slime-sim --surface: the surfaces of a run on disk, for data sets and tools that read meshes.

npz: one OUT/surfaces.npz with every surface's step and time, and its vertices, faces, speeds and pieces
concatenated (vertex_start and face_start index each surface's rows; faces index its own vertices). ply:
one OUT/surfaces/step_NNNNNN.ply per surface (trimesh writes it; any mesh tool reads it)."""
import os

import numpy as np


class SurfaceWriter:
    """Called with every frame; keeps the ones that carry a surface."""

    def __init__(self, out, kind):
        self.out, self.kind = out, kind
        self.steps, self.times, self.parts = [], [], []
        if kind == 'ply':
            os.makedirs(os.path.join(out, 'surfaces'), exist_ok=True)

    def __call__(self, frame):
        surface = frame.reports.get('surface')
        if surface is None:
            return
        self.steps.append(frame.step)
        self.times.append(frame.time)
        if self.kind == 'ply':
            import trimesh
            trimesh.Trimesh(surface.vertices, surface.faces, process=False).export(
                os.path.join(self.out, 'surfaces', f'step_{frame.step:06d}.ply'))
        else:
            self.parts.append(surface)

    def finish(self):
        """Write what is kept; returns the summary's entry (where, how many)."""
        if self.kind == 'ply':
            return {'ply': os.path.join(self.out, 'surfaces'), 'count': len(self.steps)}
        os.makedirs(self.out, exist_ok=True)
        path = os.path.join(self.out, 'surfaces.npz')
        counts = [(len(s.vertices), len(s.faces)) for s in self.parts]
        starts = np.cumsum([(0, 0)] + counts, axis=0)
        empty = (np.zeros((0, 3), np.float32), np.zeros((0, 3), np.uint32), np.zeros(0, np.float32),
                 np.zeros(0, np.int64))
        join = (lambda attr, k: np.concatenate([getattr(s, attr) for s in self.parts]) if self.parts else empty[k])
        np.savez_compressed(path, steps=np.array(self.steps, np.int64), times=np.array(self.times),
                            vertex_start=starts[:, 0], face_start=starts[:, 1], vertices=join('vertices', 0),
                            faces=join('faces', 1), speed=join('speed', 2), piece=join('piece', 3))
        return {'npz': path, 'count': len(self.steps)}


def read_surfaces(path):
    """[(step, time, vertices, faces)] of a surfaces.npz, as SurfaceWriter wrote it."""
    data = np.load(path)
    v, f = data['vertex_start'], data['face_start']
    return [(int(data['steps'][k]), float(data['times'][k]), data['vertices'][v[k]:v[k + 1]],
             data['faces'][f[k]:f[k + 1]]) for k in range(len(data['steps']))]
