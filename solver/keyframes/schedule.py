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
from dataclasses import dataclass

import numpy as np

from ..rotation import rotation_matrix
from .keyframe import KeyframeError, check
from .sampling import Limits, Sampled, sample_keyframe


@dataclass(eq=False)
class Entry:
    """A scheduled keyframe: its particles in the mesh's frame (centred), the
    fill's facts and the mesh to draw. `points` becomes None once its segment
    is over (the pairing lives on in the controller's targets): a stream of
    keyframes keeps the particles of the ones ahead only."""
    keyframe: object
    points: np.ndarray
    info: dict
    outline: tuple


class ParticleCache:
    """Sampled keyframes (Sampled) by file, modification time and parameters."""

    def __init__(self, size=16):
        self.size = size
        self._items = OrderedDict()
        self.hits = 0

    def get(self, kf, count, spacing, limits, advance=None):
        try:
            stat = os.stat(kf.mesh)
        except FileNotFoundError:
            raise KeyframeError(f'mesh {kf.mesh!r} does not exist (give a local file path)') from None
        key = (os.path.abspath(kf.mesh), stat.st_mtime_ns, stat.st_size, count, spacing, kf.scale, kf.fit_volume,
               limits)
        if key in self._items:
            self._items.move_to_end(key)
            self.hits += 1
            return self._items[key]
        sampled = sample_keyframe(kf, count, spacing, limits, advance)
        self._items[key] = sampled
        if len(self._items) > self.size:
            self._items.popitem(last=False)
        return sampled


class Schedule:
    """Keyframes sorted by target time; each entry keeps its sampled particles."""

    def __init__(self, count, spacing, dt, limits=Limits(), cache=None):
        self.count, self.spacing, self.dt = count, spacing, dt
        self.limits = limits
        self.cache = cache or ParticleCache()
        self._entries = {}  # id -> Entry

    def add(self, kf, now, sampled=None, advance=None):
        """Check, sample and insert (or replace) a keyframe; returns the sampling info.

        `sampled` (a Sampled made elsewhere, e.g. by the node's mesh worker)
        skips the sampling; advance: the sampling's progress (sample_keyframe)."""
        check(kf, now, self.dt)
        if sampled is None:
            try:
                sampled = self.cache.get(kf, self.count, self.spacing, self.limits, advance)
            except OSError as exc:
                raise KeyframeError(f'keyframe {kf.id!r}: cannot read {kf.mesh!r}: {exc}') from exc
            except KeyframeError as exc:
                raise KeyframeError(f'keyframe {kf.id!r}: {exc}') from None
        elif not isinstance(sampled, Sampled) or sampled.points.shape != (self.count, 3):
            raise KeyframeError(f'keyframe {kf.id!r}: its particles were sampled for another body')
        self._entries[kf.id] = Entry(kf, sampled.points, sampled.info, sampled.outline)
        return sampled.info

    def remove(self, kf_id):
        if kf_id not in self._entries:
            raise KeyframeError(f"no keyframe {kf_id!r}; scheduled: {', '.join(self._entries) or 'none'}")
        del self._entries[kf_id]

    def clear(self):
        self._entries.clear()

    def ordered(self):
        return sorted(self._entries.values(), key=lambda e: e.keyframe.target_time(self.dt))

    def ids(self):
        return set(self._entries)

    def __len__(self):
        return len(self._entries)

    @staticmethod
    def position(entry, centre):
        """Where the entry's particles' centroid goes: its keyframe's position, or `centre`."""
        kf = entry.keyframe
        return np.asarray(kf.position if kf.position is not None else centre, dtype=np.float64)

    def world_particles(self, entry, centre):
        """The entry's particles posed in the world: rotated, centroid at position(entry, centre)."""
        return entry.points @ rotation_matrix(entry.keyframe.orientation).T + self.position(entry, centre)
