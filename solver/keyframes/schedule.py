"""Keyframes as a schedule that may change while the simulation runs.

A Keyframe is a mesh file, the time at which the body should take its shape
(a step index or a simulation time), a pose (position of the particles'
centroid, orientation quaternion w, x, y, z) and a scale. `add` replaces a
keyframe of the same id; `remove` and `clear` take them away. Every keyframe
is checked and sampled when it is added, so a bad one is refused at once
(KeyframeError) and the schedule is left as it was; sampled particles are
cached by file, modification time and parameters, so adding the same mesh
again costs nothing."""
import os
from collections import OrderedDict

import numpy as np

from .keyframe import KeyframeError, check
from .mesh_fill import load_mesh, require_file, sample_exact


def rotation_matrix(q):
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


class ParticleCache:
    """Keyframe particles in the mesh's own frame, centred, by file and parameters."""

    def __init__(self, size=16):
        self.size = size
        self._items = OrderedDict()
        self.hits = 0

    def get(self, kf, count, spacing, max_faces):
        require_file(kf.mesh)
        stat = os.stat(kf.mesh)
        key = (os.path.abspath(kf.mesh), stat.st_mtime_ns, stat.st_size, count, spacing, kf.scale, kf.fit_volume)
        if key in self._items:
            self._items.move_to_end(key)
            self.hits += 1
            return self._items[key]
        mesh = load_mesh(kf.mesh, max_faces)
        mesh.apply_scale(kf.scale)
        body_volume = count * spacing ** 3
        if kf.fit_volume:
            volume = mesh.volume if mesh.is_watertight else None
            if not volume or volume <= 0:
                raise KeyframeError(f'keyframe {kf.id!r}: fit_volume needs a watertight mesh with a volume')
            mesh.apply_scale((body_volume / volume) ** (1.0 / 3.0))
        points, used = sample_exact(mesh, count, spacing)
        points -= points.mean(axis=0)
        volume = float(mesh.volume) if mesh.is_watertight else count * used ** 3  # open: the fill's
        info = {'spacing_used': used, 'spacing_ratio': used / spacing, 'mesh_volume': volume,
                'body_volume': body_volume, 'volume_ratio': volume / body_volume,
                'watertight': bool(mesh.is_watertight)}
        self._items[key] = (points, info)
        if len(self._items) > self.size:
            self._items.popitem(last=False)
        return points, info


class Schedule:
    """Keyframes sorted by target time; each entry keeps its sampled particles."""

    def __init__(self, count, spacing, dt, max_faces=2_000_000, cache=None):
        self.count, self.spacing, self.dt = count, spacing, dt
        self.max_faces = max_faces
        self.cache = cache or ParticleCache()
        self._entries = {}  # id -> (Keyframe, local particles, info)

    def add(self, kf, now):
        """Check, sample and insert (or replace) a keyframe; returns the sampling info."""
        check(kf, now, self.dt)
        try:
            points, info = self.cache.get(kf, self.count, self.spacing, self.max_faces)
        except OSError as exc:
            raise KeyframeError(f'keyframe {kf.id!r}: cannot read {kf.mesh!r}: {exc}') from exc
        except KeyframeError as exc:
            raise KeyframeError(f'keyframe {kf.id!r}: {exc}') from None
        self._entries[kf.id] = (kf, points, info)
        return info

    def remove(self, kf_id):
        if kf_id not in self._entries:
            raise KeyframeError(f"no keyframe {kf_id!r}; scheduled: {', '.join(self._entries) or 'none'}")
        del self._entries[kf_id]

    def clear(self):
        self._entries.clear()

    def ordered(self):
        return sorted(self._entries.values(), key=lambda e: e[0].target_time(self.dt))

    def __len__(self):
        return len(self._entries)

    def world_particles(self, entry, centre):
        """The entry's particles posed in the world: rotated, centroid at its position (or `centre`)."""
        kf, points, _ = entry
        where = np.asarray(kf.position if kf.position is not None else centre, dtype=np.float64)
        return points @ rotation_matrix(kf.orientation).T + where
