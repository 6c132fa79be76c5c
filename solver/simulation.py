"""Compose the effects a scene names into one step.

    step:  [reorder by cell]  ->  n substeps of h = dt / n, each:
               neighbours  ->  dv = sum_e weight_e dv_e  ->  v += dv, x += h v
               (symplectic Euler)  ->  walls
           ->  health check (stop, or redo the step with more substeps)  ->  Frame

n is 1 unless the scene asks for `time.adaptive`, which picks n each step from
the CFL, force and sound-speed limits. Whatever n is, the output step stays
dt: keyframe times, the shape-matching lag (in output steps) and what the
node publishes do not change with it.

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
from .health import Guard, UnstableError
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


@njit(cache=True)
def _max_norm2(a):
    """Largest squared row norm (serial: a reduction, no scratch)."""
    top = 0.0
    for i in range(a.shape[0]):
        s2 = a[i, 0] * a[i, 0] + a[i, 1] * a[i, 1] + a[i, 2] * a[i, 2]
        if s2 > top or not math.isfinite(s2):
            top = s2 if math.isfinite(s2) else math.inf
    return top


class Simulation:
    """A running scene. `step()` advances one time step and returns its Frame.

    Attributes read by effects (the step context): x, v, dt (the output step),
    h (the substep being taken; dt without time.adaptive), substep (its index),
    step_index (the output step being taken), model, grid."""

    def __init__(self, scene):
        self.scene = scene
        self.model, v0 = build_model(scene)
        self.x = self.model.rest_positions.copy()
        self.v = v0
        self.dt = scene.time.dt
        self.h = self.dt
        self.substep, self.substeps = 0, 1
        self.cfl_number = 0.0  # largest speed x h / spacing at the start of the last step
        self.step_index = 0
        self.time = 0.0
        self.capped = 0
        self._max_accel = 0.0  # of the last substep, for the adaptive force limit
        self._bad_effect = None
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
        self.guard = Guard(scene, self.model.count)
        self.rollback = self.guard.params['on_failure'] == 'rollback'
        self._saved = (np.empty_like(self.x), np.empty_like(self.v))
        self._watch = None  # (particle, {effect: |dv| summed}) while a failed step is diagnosed
        self.retries = 0  # steps redone with more substeps so far
        self.control = None
        self._pairing = None  # control_pairing()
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

    def add_keyframe(self, keyframe, sampled=None):
        """Schedule (or replace, by id) a keyframe; returns its sampling info.

        `sampled`: its particles sampled elsewhere (keyframes.sampling.Sampled,
        from the node's mesh worker). Raises KeyframeError, leaving the
        schedule as it was, if it cannot be used. The keyframe machinery is
        built on the first call only."""
        if self.control is None:
            from .keyframes.control import Controller
            from .keyframes.keyframe import CONTROL
            params = self.scene.control or check_section({}, CONTROL, self.scene.source, 'control')
            self.control = Controller(self, params)
            self.control.pairing = self._pairing
            self._track_particle_arrays()
            self.seconds.update(keyframes=0.0, keyframe_metrics=0.0)
        return self.control.add(keyframe, sampled)

    def check_alpha(self, alpha):
        """ValueError unless set_alpha(alpha) would work (None: back to the scene's blend)."""
        if alpha is None:
            return
        if not 0.0 <= alpha <= 1.0:
            raise ValueError(f'alpha must be in [0, 1], got {alpha}')
        if 'sph' not in self.effects or 'shape_matching' not in self.effects:
            raise ValueError('alpha can change only in a scene that runs both sph and shape_matching '
                             '(an effect with weight 0 at the start was never built)')

    def set_alpha(self, alpha):
        """Change equation 1's blend while running (None: the scene's weights again); both blended effects
        must exist."""
        self.check_alpha(alpha)
        weights = blend_weights(self.scene)
        for name in ('sph', 'shape_matching'):
            if name in self.effects:
                self.effects[name].weight = weights[name] if alpha is None else \
                    (alpha if name == 'sph' else 1.0 - alpha)

    def weights(self):
        """The weights in force of the effects that are blended (equation 1): effect name -> weight."""
        return {name: effect.weight for name, effect in self.effects.items() if hasattr(effect, 'weight')}

    def control_settings(self, keys=None):
        """The keyframe control parameters in force (only `keys`, if given)."""
        from .keyframes.keyframe import CONTROL
        params = self.control.params if self.control is not None else \
            (self.scene.control or check_section({}, CONTROL, self.scene.source, 'control'))
        return dict(params) if keys is None else {k: params[k] for k in keys}

    def check_control(self, **changes):
        """The control parameters with `changes` applied, checked; SceneError or ValueError if invalid."""
        from .keyframes.keyframe import CONTROL
        merged = check_section({**self.control_settings(), **changes}, CONTROL, 'parameter', 'control')
        steering = self.control is not None or changes.get('method') == 'reference'
        if steering and merged.method == 'reference' and 'shape_matching' not in self.effects:
            raise ValueError('method reference needs shape_matching, which this scene does not run')
        return merged

    def set_control(self, **changes):
        """Change keyframe control parameters (method, speed, beta, ...) while running."""
        merged = self.check_control(**changes)
        if self.control is not None:
            self.control.params = merged
            self.control.current = None  # the next step restarts the segment with the new settings
        self.scene = replace(self.scene, control=merged)

    def control_pairing(self, pairing):
        """Pair keyframes sampled elsewhere (add_keyframe's `sampled`) through `pairing(source, target,
        principal) -> job with done() and result()`, instead of in the step (keyframes.worker.MeshWorker.pair)."""
        self._pairing = pairing
        if self.control is not None:
            self.control.pairing = pairing

    def keyframe_ids(self):
        return set() if self.control is None else self.control.schedule.ids()

    def keyframe_limits(self):
        """What a keyframe mesh may cost here (keyframes.sampling.Limits), from the control parameters."""
        from .keyframes.sampling import Limits
        p = self.control_settings()
        return Limits(p['max_faces'], p['min_volume_ratio'], p['max_volume_ratio'])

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
        """One output step, unchecked and without a Frame (step() checks and builds one).

        `seconds` accumulates the wall time of each part of the step (neighbours,
        each effect by name, integration) for benchmarks and summaries."""
        self._reorder_if_due()
        self._take_step(1)
        self._after_step()

    def _after_step(self):
        """The keyframe controller's end of step (metrics, reached keyframes), timed."""
        if self.control is not None:
            t0 = time.perf_counter()
            self.control.after_step(self)
            self.seconds['keyframe_metrics'] += time.perf_counter() - t0

    def _reorder_if_due(self):
        every = self.scene.reorder_every
        if self.grid is not None and every and self.step_index % every == 0:
            t0 = time.perf_counter()
            self.grid.build(self.x)
            self.reorder(self.grid.order)
            self.seconds['neighbors'] += time.perf_counter() - t0

    def substeps_needed(self, vmax):
        """Substeps for the coming step (vmax: the largest speed now): time.adaptive's
        choice, else time.substeps."""
        limits = self.scene.time.adaptive
        if limits is None:
            return self.scene.time.substeps
        spacing = self.model.spacing
        h = self.dt
        if vmax > 0.0:
            h = min(h, limits.cfl * spacing / vmax)
        if self._max_accel > 0.0:
            h = min(h, limits.force * math.sqrt(spacing / self._max_accel))
        if 'sph' in self.effects:
            sph = self.effects['sph']
            h = min(h, limits.sound * sph.support / math.sqrt(sph.c2))
        if not h > 0.0:  # a non-finite speed: the check will catch it
            return limits.max_substeps
        return int(min(limits.max_substeps, max(1, math.ceil(self.dt / h - 1e-9))))

    def _take_step(self, refine):
        """The substeps of one output step; `refine` multiplies their number (a retry)."""
        clock = time.perf_counter
        speed = math.sqrt(_max_norm2(self.v))
        n = self.substeps_needed(speed) * refine
        h = self.dt / n
        self.substeps, self.h = n, h
        self.cfl_number = speed * h / self.model.spacing
        vmax = math.inf if self.scene.time.cfl is None else self.scene.time.cfl * self.model.spacing / h
        self._bad_effect = None
        if self.control is not None:
            self.control.before_velocity(self)
        t_start = self.time
        for k in range(n):
            self.substep = k
            t1 = clock()
            if self.grid is not None:
                self.grid.build(self.x)
            self.dv[:] = 0.0
            t2 = clock()
            self.seconds['neighbors'] += t2 - t1
            t1 = t2
            for name, effect in self.velocity_effects:
                before = self._watched_dv()
                effect.add_velocity(self, self.dv)
                if self._bad_effect is None and not math.isfinite(_max_norm2(self.dv)):
                    self._bad_effect = name
                self._blame(name, before)
                t2 = clock()
                self.seconds[name] += t2 - t1
                t1 = t2
            if self.control is not None:
                before = self._watched_dv()
                self.control.adjust_velocity(self, self.dv)
                self._blame('keyframes', before)
                t2 = clock()
                self.seconds['keyframes'] += t2 - t1
                t1 = t2
            if self.scene.time.adaptive is not None:
                self._max_accel = math.sqrt(_max_norm2(self.dv)) / h
            self.capped = _integrate(self.x, self.v, self.dv, h, vmax)
            t2 = clock()
            self.seconds['integrate'] += t2 - t1
            t1 = t2
            for name, effect in self.collision_effects:
                effect.collide(self)
                t2 = clock()
                self.seconds[name] += t2 - t1
                t1 = t2
            self.time = t_start + (k + 1) * h
        self.step_index += 1
        self.time = self.step_index * self.dt

    def _watched_dv(self):
        return None if self._watch is None else self.dv[self._watch[0]].astype(np.float64)

    def _blame(self, name, before):
        if before is not None:
            change = float(np.linalg.norm(self.dv[self._watch[0]] - before))
            self._watch[1][name] = self._watch[1].get(name, 0.0) + change

    def step(self):
        """One output step, health-checked; returns its Frame.

        A failed check raises UnstableError with the report, or with
        guard.on_failure rollback first redoes the step from its start with
        2x, 4x ... the substeps, up to guard.max_retries times."""
        self._reorder_if_due()
        self._save()
        retries = self.guard.params['max_retries'] if self.rollback else 0
        for attempt in range(retries + 1):
            self._take_step(2 ** attempt)
            report = self.guard.check(self, self._bad_effect)
            if report is None:
                break
            if attempt == retries:
                if report['effect'] is None:
                    report['effect'] = self._diagnose(self.guard.worst, 2 ** attempt)
                raise UnstableError(report)
            self._restore()
            self.retries += 1
        self._after_step()
        return self.frame()

    def _diagnose(self, particle, refine):
        """Run the failed step again from its start, summing each effect's velocity change
        on `particle`; the name of the largest (the state is left as that run ends)."""
        self._restore()
        self._watch = (particle, {})
        try:
            self._take_step(refine)
        finally:
            blame, self._watch = self._watch[1], None
        return max(blame, key=blame.get) if blame else None

    def _save(self):
        x, v = self._saved
        x[...] = self.x
        v[...] = self.v
        self._saved_scalars = (self.step_index, self.time, self._max_accel)
        for part in [*self.effects.values(), self.control]:
            if part is not None:
                part.save()

    def _restore(self):
        x, v = self._saved
        self.x[...] = x
        self.v[...] = v
        self.step_index, self.time, self._max_accel = self._saved_scalars
        for part in [*self.effects.values(), self.control]:
            if part is not None:
                part.restore()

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
        metrics = dict(self.control.metrics) if self.control is not None else {}
        return Frame(self.step_index, self.time, ordered(self.x), ordered(self.v), fields, metrics)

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
