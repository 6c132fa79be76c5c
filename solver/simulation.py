"""Compose the effects a scene names into one step.

    step:  [reorder by cell]  ->  neighbours  ->  dv = sum_e weight_e dv_e
           ->  v += dv, x += dt v (symplectic Euler)  ->  walls  ->  Frame

The paper's equation 1, v = alpha u + (1 - alpha) v_sm, is a choice of
weights: sph adds alpha times its velocity change, shape_matching (1 - alpha)
times its own, gravity (in both u and v_sm) once. An effect whose weight is
zero is not built, so it costs nothing: no kernel compiled, no array, no call.
"""
import math
import time
from dataclasses import replace

import numpy as np
from numba import njit, prange

from . import effects as effect_registry
from .frame import Frame
from .model import build_model
from .neighbors import NeighborGrid
from .scene import load_scene
from .schema import Params, check_section


def blend_weights(scene):
    """Effect name -> weight in the velocity update (equation 1)."""
    weights = {name: 1.0 for name in scene.effects}
    if scene.alpha is not None:
        weights['sph'] = scene.alpha
        weights['shape_matching'] = 1.0 - scene.alpha
    return weights


@njit(cache=True, parallel=True)
def _integrate(x, v, dv, dt, vmax):
    """v += dv; cap |v| at vmax; x += dt v. Returns how many speeds were capped."""
    capped = 0
    vmax2 = vmax * vmax
    for i in prange(x.shape[0]):
        v0 = v[i, 0] + dv[i, 0]
        v1 = v[i, 1] + dv[i, 1]
        v2 = v[i, 2] + dv[i, 2]
        s2 = v0 * v0 + v1 * v1 + v2 * v2
        if s2 > vmax2:
            scale = vmax / math.sqrt(s2)
            v0 *= scale
            v1 *= scale
            v2 *= scale
            capped += 1
        v[i, 0] = v0
        v[i, 1] = v1
        v[i, 2] = v2
        x[i, 0] += dt * v0
        x[i, 1] += dt * v1
        x[i, 2] += dt * v2
    return capped


class Simulation:
    """A running scene. `step()` advances one time step and returns its Frame.

    Attributes read by effects (the step context): x, v, dt, step_index (the
    step being taken), model, grid."""

    def __init__(self, scene):
        self.scene = scene
        self.model, v0 = build_model(scene)
        self.x = self.model.rest_positions.copy()
        self.v = v0
        self.dt = scene.time.dt
        self.step_index = 0
        self.time = 0.0
        self.capped = 0
        weights = blend_weights(scene)
        self.effects = {}
        for name, params in scene.effects.items():
            if weights[name] > 0.0:
                module = effect_registry.load(name, scene.source)
                self.effects[name] = module.Effect(params, self.model, weights[name])
        self.velocity_effects = [(k, e) for k, e in self.effects.items() if e.stage == 'velocity']
        self.collision_effects = [(k, e) for k, e in self.effects.items() if e.stage == 'collision']
        self.seconds = dict.fromkeys(['neighbors', *self.effects, 'integrate'], 0.0)
        radii = [e.support for e in self.effects.values() if e.needs_neighbors]
        self.grid = NeighborGrid(self.model.count, max(radii)) if radii else None
        self.dv = np.zeros_like(self.x)
        cfl = scene.time.cfl
        self.vmax = math.inf if cfl is None else cfl * scene.spacing / self.dt
        self.control = None
        self._track_particle_arrays()
        for kf in scene.keyframes:
            self.add_keyframe(kf)

    @classmethod
    def from_file(cls, path):
        return cls(load_scene(path))

    def _track_particle_arrays(self):
        m = self.model
        arrays = [(self.x, 0), (self.v, 0), (m.mass, 0), (m.rest_positions, 0), (m.body, 0), (m.ids, 0)]
        for part in [*self.effects.values(), self.control]:
            arrays += part.particle_arrays() if part is not None else []
        self._arrays = arrays
        self._scratch = np.empty(max(a.nbytes for a, _ in arrays), dtype=np.uint8)

    def add_keyframe(self, keyframe):
        """Schedule (or replace, by id) a keyframe; returns its sampling info.

        Raises KeyframeError, leaving the schedule as it was, if it cannot be
        used. The keyframe machinery is built on the first call only."""
        if self.control is None:
            from .keyframes.control import Controller
            from .keyframes.keyframe import CONTROL
            params = self.scene.control or check_section({}, CONTROL, self.scene.source, 'control')
            self.control = Controller(self, params)
            self._track_particle_arrays()
            self.seconds.update(keyframes=0.0, keyframe_metrics=0.0)
        return self.control.add(keyframe)

    def set_alpha(self, alpha):
        """Change equation 1's blend while running; both blended effects must exist."""
        if not 0.0 <= alpha <= 1.0:
            raise ValueError(f'alpha must be in [0, 1], got {alpha}')
        if 'sph' not in self.effects or 'shape_matching' not in self.effects:
            raise ValueError('alpha can change only in a scene that runs both sph and shape_matching '
                             '(an effect with weight 0 at the start was never built)')
        self.effects['sph'].weight = alpha
        self.effects['shape_matching'].weight = 1.0 - alpha

    def set_control(self, **changes):
        """Change keyframe control parameters (method, speed, beta, ...) while running."""
        from .keyframes.keyframe import CONTROL
        base = self.control.params if self.control is not None else (self.scene.control or {})
        merged = check_section({**base, **changes}, CONTROL, 'parameter', 'control')
        if self.control is not None:
            if merged.method == 'reference' and 'shape_matching' not in self.effects:
                raise ValueError('method reference needs shape_matching, which this scene does not run')
            self.control.params = merged
            self.control.current = None  # the next step restarts the segment with the new settings
        self.scene = replace(self.scene, control=merged)

    def remove_keyframe(self, keyframe_id):
        if self.control is None:
            from .keyframes.keyframe import KeyframeError
            raise KeyframeError(f'no keyframe {keyframe_id!r}; none is scheduled')
        self.control.remove(keyframe_id)

    def clear_keyframes(self):
        if self.control is not None:
            self.control.clear()

    def reorder(self, order):
        """Permute every per-particle array so that particle order[k] becomes k."""
        for array, axis in self._arrays:
            out = self._scratch[:array.nbytes].view(array.dtype).reshape(array.shape)
            np.take(array, order, axis=axis, out=out)
            array[...] = out
        for effect in self.effects.values():
            effect.reordered()

    def advance(self):
        """One time step, without building a Frame (for runs that only need the end).

        `seconds` accumulates the wall time of each part of the step (neighbours,
        each effect by name, integration) for benchmarks and summaries."""
        clock = time.perf_counter
        t0 = clock()
        if self.grid is not None:
            self.grid.build(self.x)
            every = self.scene.reorder_every
            if every and self.step_index % every == 0:
                self.reorder(self.grid.order)
                self.grid.build(self.x)
        self.dv[:] = 0.0
        t1 = clock()
        self.seconds['neighbors'] += t1 - t0
        if self.control is not None:
            self.control.before_velocity(self)
        for name, effect in self.velocity_effects:
            effect.add_velocity(self, self.dv)
            t2 = clock()
            self.seconds[name] += t2 - t1
            t1 = t2
        if self.control is not None:
            self.control.adjust_velocity(self, self.dv)
            t2 = clock()
            self.seconds['keyframes'] += t2 - t1
            t1 = t2
        self.capped = _integrate(self.x, self.v, self.dv, self.dt, self.vmax)
        t2 = clock()
        self.seconds['integrate'] += t2 - t1
        t1 = t2
        for name, effect in self.collision_effects:
            effect.collide(self)
            t2 = clock()
            self.seconds[name] += t2 - t1
            t1 = t2
        self.step_index += 1
        self.time = self.step_index * self.dt
        if self.control is not None:
            self.control.after_step(self)
            self.seconds['keyframe_metrics'] += clock() - t1

    def frame(self):
        """The current state as a Frame, particles in step-0 order."""
        ids = self.model.ids

        def ordered(a):
            out = np.empty_like(a)
            out[ids] = a
            return out

        fields = {'speed': ordered(np.linalg.norm(self.v, axis=1).astype(np.float32)),
                  'body': ordered(self.model.body)}
        for effect in self.effects.values():
            fields.update({k: ordered(a) for k, a in effect.fields().items()})
        if self.control is not None and self.control.key_tree is not None:
            fields['keyframe_target'] = ordered(self.control.targets)
        metrics = dict(self.control.metrics) if self.control is not None else {}
        return Frame(self.step_index, self.time, ordered(self.x), ordered(self.v), fields, metrics)

    def step(self):
        self.advance()
        return self.frame()

    def warm_up(self, steps=2):
        """Compile every kernel this scene uses on a tiny copy of it; returns seconds."""
        start = time.perf_counter()
        body = self.scene.bodies[0]
        tiny = Params(shape='box', center=body.center, velocity=body.velocity,
                      size=(3 * self.scene.spacing,) * 3)
        sim = Simulation(replace(self.scene, bodies=[tiny]))
        for _ in range(steps):
            sim.step()
        return time.perf_counter() - start
