"""Everything a step changes, in one place: the State.

Positions, velocities and every array an effect or the keyframe controller
keeps from one step to the next are declared here once (`declare`), so that
the three things that must treat them alike do: sorting the particles by
cell (`reorder`), saving a step's start and going back to it when the health
check sends the step back (`save`, `restore`). Scratch that is overwritten
before it is read is not state and is not declared."""
from typing import NamedTuple

import numpy as np


class Kept(NamedTuple):
    """An array an effect keeps between steps. axis: its particle axis (None: not per particle, never
    reordered); rolled_back: a step changes it, so it is saved and restored with the step."""
    name: str
    array: np.ndarray
    axis: object = 0
    rolled_back: bool = True


class State:
    """x, v (float32, N x 3) and the particles' order: `ids[k]` is the step-0 index of the particle in
    slot k, `mass`, `body` and `material` (its index in model.materials) follow the particles; `step` and
    `time` count output steps."""

    def __init__(self, model, velocities):
        self.x = model.rest_positions.copy()
        self.v = np.ascontiguousarray(velocities, dtype=model.rest_positions.dtype)
        self.ids = model.ids.copy()
        self.mass = model.mass.copy()
        self.body = model.body.copy()
        self.material = model.material.copy()
        self.step = 0
        self.time = 0.0
        self.kept = {}     # name -> Kept
        self._saved = {}   # name -> copy, for the rolled-back ones
        self._scratch = np.empty(0, dtype=np.uint8)
        for name, rolled_back in (('x', True), ('v', True), ('ids', False), ('mass', False), ('body', False),
                                  ('material', False)):
            self.declare(Kept(name, getattr(self, name), 0, rolled_back))

    @property
    def count(self):
        return self.x.shape[0]

    def declare(self, kept):
        """Keep `kept.array` under `kept.name` (not in a step: this allocates its copies)."""
        if kept.name in self.kept:
            raise ValueError(f'state {kept.name!r} is declared twice')
        if kept.axis is not None and kept.array.shape[kept.axis] != self.count:
            raise ValueError(f'state {kept.name!r}: axis {kept.axis} has {kept.array.shape[kept.axis]} entries, '
                             f'not one per particle ({self.count})')
        self.kept[kept.name] = kept
        if kept.rolled_back:
            self._saved[kept.name] = np.empty_like(kept.array)
        if kept.axis is not None and kept.array.nbytes > self._scratch.nbytes:
            self._scratch = np.empty(kept.array.nbytes, dtype=np.uint8)

    def save(self):
        """Keep the start of a step: every rolled-back array, the step and the time."""
        for name, copy in self._saved.items():
            copy[...] = self.kept[name].array
        self._saved_clock = (self.step, self.time)

    def restore(self):
        """Back to what save() kept."""
        for name, copy in self._saved.items():
            self.kept[name].array[...] = copy
        self.step, self.time = self._saved_clock

    def reorder(self, order):
        """Permute every per-particle array so that the particle in slot order[k] moves to slot k."""
        for kept in self.kept.values():
            if kept.axis is None:
                continue
            array = kept.array
            out = self._scratch[:array.nbytes].view(array.dtype).reshape(array.shape)
            np.take(array, order, axis=kept.axis, out=out)
            array[...] = out

    def in_step0_order(self, array):
        """A copy of a per-particle array (particle axis 0) indexed by step-0 index."""
        out = np.empty_like(array)
        out[self.ids] = array
        return out
