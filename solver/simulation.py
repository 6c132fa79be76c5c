"""Compose the effects a scene names into one step.

    step:  [reorder by cell]  ->  n substeps of h = dt / n, each:
               neighbours  ->  dv = sum_e weight_e dv_e  ->  v += dv, x += h v
               (symplectic Euler)  ->  walls (and colliders, alternating)
           ->  health check (stop, or redo the step with more substeps)  ->  Frame

n is 1 unless the scene asks for `time.adaptive`, which picks n each step from
the CFL and force limits and each effect's largest stable substep. Whatever n
is, the output step stays dt: keyframe times, the shape-matching lag (in
output steps) and what the node publishes do not change with it.

That is `time.integrator: explicit`, the reference. With `sweeps` the
effects that do not relax (gravity, sph) add their change first and the one
that does (shape matching) takes it into `time.sweeps` passes over the
substep, the walls' speculative contact inside each (`_relax`): the
damping's many pulls per substep are what let a substep be long.

The pieces: the Model (static: masses, rest shape), the State (everything a
step changes, declared by whoever keeps it), the effects (hooks in
effects/base.py; equation 1's weights from blend.py), the keyframe Controller,
and the Frame with its events, which is all a step returns. An effect whose
weight is zero is not built, so it costs nothing: no kernel compiled, no
array, no call.
"""
import copy
import math
import time
from dataclasses import dataclass, replace

import numpy as np
from numba import njit, prange

from . import blend, materials
from . import effects as effect_registry
from .footprint import kernels_cached
from .frame import Frame, Notice
from .health import Guard, UnstableError, describe
from .model import build_model
from .neighbors import NeighborGrid
from .progress import QUIET
from .scene import load_scene
from .schema import Params, check_section
from .state import Kept, State

SETTLE = 2  # passes in which several collision effects (walls, colliders) push the particles out of each other
FIRST_STEP = "the first step (neighbour tables, clusters, a keyframe's pairing unless prepared)"
PREPARE = "the first step's set-up: the particles reordered, a keyframe due from the start paired"
WARM_UP_KEYFRAME_STEPS = 4  # steps between the keyframes of a warm-up's tiny copy (and before the first)
CFL_WARNING = 0.5  # a Notice when the CFL number rises over this (or over time.adaptive.cfl, if higher)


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


@njit(cache=True, parallel=True)
def _frame_arrays(ids, x, v, mass, out_x, out_v, speed):
    """Positions, velocities and speeds in step-0 order (particle i to slot ids[i]), and the kinetic energy
    (summed in float64 in one order, whatever the threads): one pass where numpy took five (0.9 ms at 10k)."""
    for i in prange(x.shape[0]):
        k = ids[i]
        v0, v1, v2 = v[i, 0], v[i, 1], v[i, 2]
        out_x[k, 0], out_x[k, 1], out_x[k, 2] = x[i, 0], x[i, 1], x[i, 2]
        out_v[k, 0], out_v[k, 1], out_v[k, 2] = v0, v1, v2
        speed[k] = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    energy = 0.0
    for i in range(x.shape[0]):
        v0, v1, v2 = np.float64(v[i, 0]), np.float64(v[i, 1]), np.float64(v[i, 2])
        energy += np.float64(mass[i]) * (v0 * v0 + v1 * v1 + v2 * v2)
    return 0.5 * energy


@dataclass
class Substep:
    """What an effect needs to know about the substep being taken: the output step dt, this substep's
    length h, its index among `count`, and the step's shared NeighborGrid (or None)."""
    dt: float
    h: float
    index: int = 0
    count: int = 1
    grid: object = None


class Laps:
    """Adds the wall time since the last lap to seconds[name]: the step's timing table."""

    def __init__(self, seconds):
        self.seconds = seconds
        self.last = time.perf_counter()

    def __call__(self, name):
        now = time.perf_counter()
        self.seconds[name] += now - self.last
        self.last = now


class Simulation:
    """A running scene. `step()` advances one output step and returns its Frame.

    `state` is what changes, `model` what does not; `seconds` accumulates the
    wall time of each part of the step (neighbours, each effect by name,
    integration, keyframes) for benchmarks and summaries."""

    def __init__(self, scene, progress=QUIET, model=None):
        self.scene = scene
        self.progress = progress  # told the set-up's long parts (progress.Quiet: nothing)
        built = materials.single(scene)  # one material among the bodies: that one as the scene's own
        self.model, v0 = build_model(built, progress) if model is None else model  # (Model, velocities) given:
        # the bodies sampled already (solver.spawn)
        self.state = State(self.model, v0)
        self.dt = scene.time.dt
        self.substep = Substep(self.dt, self.dt)
        self._max_accel = np.zeros(1)  # of the last substep, for time.adaptive's force limit
        self.state.declare(Kept('max_acceleration', self._max_accel, None))
        self._bad_effect = None
        classes = effect_registry.classes(built.effects, scene.source)
        self.effects = {}
        self._alpha = built.alpha  # what set_alpha(None) restores
        self.material_names = materials.names(scene)  # the frames' `material` field: an index in these
        self._labels = materials.labels(self.material_names, self.model.materials)
        for name, weight in materials.weights(built, self.model.materials, classes).items():
            if weight > 0.0:
                effect = classes[name](built.effects[name], self.model, weight, self.dt)
                for kept in effect.kept():
                    self.state.declare(kept._replace(name=f'{name}.{kept.name}'))
                self.effects[name] = effect
        self.velocity_effects = [(k, e) for k, e in self.effects.items() if e.stage == 'velocity']
        self.collision_effects = sorted(((k, e) for k, e in self.effects.items() if e.stage == 'collision'),
                                        key=lambda item: item[1].collision_order)
        self.seconds = dict.fromkeys(['neighbors', *self.effects, 'integrate'], 0.0)
        radii = [e.support for e in self.effects.values() if e.needs_neighbors]
        self.substep.grid = NeighborGrid(self.model.count, max(radii)) if radii else None
        self.dv = np.zeros_like(self.state.x)
        self.sweeps = scene.time.sweeps if scene.time.integrator == 'sweeps' else None
        if self.sweeps is not None:
            for effect in self.effects.values():
                effect.prepare_sweeps(self.sweeps)
            self.relaxing = [(k, e) for k, e in self.velocity_effects if e.relaxes]
            self.forcing = [(k, e) for k, e in self.velocity_effects if not e.relaxes]
            self._trial = None if self.relaxing else np.empty(self.state.x.shape, dtype=np.float64)
        boxes = [box for box in (e.bounds() for e in self.effects.values()) if box is not None]
        self.guard = Guard(scene.guard, scene.spacing, self.dt, self.model.count, boxes)
        self.rollback = self.guard.params.on_failure == 'rollback'
        self._watch = None  # (particle, {effect: |dv| summed}) while a failed step is diagnosed
        self._redone = 0    # rollbacks of the step being taken
        self._reordered_at = None  # the step whose reorder prepare() took ahead of it
        self._capped = 0    # speeds capped by time.cfl in the last substep
        self._cfl = 0.0     # the last step's largest speed at its start x substep / spacing
        self._cfl_over = False
        adaptive = scene.time.adaptive  # a scene that asks for larger substeps is warned beyond them only
        self.cfl_warning = CFL_WARNING if adaptive is None else max(CFL_WARNING, adaptive.cfl)
        self.steering = None  # keyframes.steering.Steering, from the first keyframe on
        self._pairing = None  # control_pairing()
        self.stop_on_keyframe_failure = False  # True: a failed step the control caused raises, as any other
        for kf in scene.keyframes:
            self.add_keyframe(kf)
        self._start = None  # keep_start()
        self._next_spawn = 0  # the first of scene.spawns not done yet

    # -- episodes ---------------------------------------------------------------------------------
    def _not_copied(self):
        """deepcopy's memo that keeps what belongs to the run's surroundings, not its state, shared: the
        simulation itself (effects that point back at it), the progress, the pairing service (a worker
        process)."""
        shared = [self, self.progress, self._pairing, getattr(self._pairing, '__self__', None)]
        return {id(o): o for o in shared if o is not None}

    def keep_start(self):
        """Keep the state as it is now (a fresh run's, before or after prepare()) for reset(): a copy of
        every array and object a run changes, about twice the state's memory (18 MB at 10k)."""
        self._start = None
        self._start = copy.deepcopy(self.__dict__, self._not_copied())

    def reset(self):
        """Back to what keep_start() kept, in place: the run from here on is the run from there, bit for bit
        at one thread (the timing table goes on adding up). A copy, not a rebuild: no body sampled, no
        keyframe mesh filled or paired again (8 ms at 10k where a new Simulation takes a second or two)."""
        if self._start is None:
            raise RuntimeError('reset() needs keep_start() first: it goes back to the state kept then')
        start, seconds, names = self._start, self.seconds, self.material_names
        self.__dict__.update(copy.deepcopy(start, self._not_copied()))
        self._start = start
        self.seconds = {**self.seconds, **seconds}
        self.material_names = names  # only ever extended: the start's labels keep their meaning, later ones too

    @classmethod
    def from_file(cls, path):
        return cls(load_scene(path))

    # -- bodies -----------------------------------------------------------------------------------
    def add_body(self, body, points=None, instead=None):
        """Add a body (a scene's body block, checked: solver.scene.check_body) now, in place: its particles at
        rest shape with its velocity, every other particle going on as it was (solver.spawn); `points`: its
        particles sampled elsewhere (the mesh worker); `instead`: the index of a body it replaces, removed in
        the same rebuild. Returns its index (the last); SpawnError, nothing changed, if it would leave the
        walls, start inside a collider, or keyframes are scheduled."""
        from .spawn import add_body
        self.__dict__.update(add_body(self, body, points, instead).__dict__)
        return len(self.scene.bodies) - 1

    def remove_body(self, index):
        """Remove body `index` (the ones after it move down by one) now, in place; SpawnError if it cannot be."""
        from .spawn import remove_body
        self.__dict__.update(remove_body(self, index).__dict__)

    # -- keyframes and live settings -------------------------------------------------------------
    def _steerable(self):
        return next((e for e in self.effects.values() if e.steers_reference), None)

    def add_keyframe(self, keyframe, sampled=None):
        """Schedule (or replace, by id) a keyframe; returns its sampling info.

        `sampled`: its particles sampled elsewhere (keyframes.sampling.Sampled,
        from the node's mesh worker). Raises KeyframeError, leaving the
        schedule as it was, if it cannot be used. The keyframe machinery is
        built on the first call only. A keyframe with a `body` steers that body
        alone; without, every particle (not both at once)."""
        if self.steering is None:
            from .keyframes.steering import Steering
            self.steering = Steering()
            self.seconds.update(keyframes=0.0, keyframe_metrics=0.0)
        if sampled is not None:
            return self.steering.add(self, keyframe, sampled)
        with self.progress.stage(f'keyframe {keyframe.id!r}: filling its mesh (lattice fills)') as advance:
            return self.steering.add(self, keyframe, None, advance)

    @property
    def control(self):
        """The keyframe controller of every particle (keyframes without a body), or None."""
        return None if self.steering is None else self.steering.controls.get(None)

    def _controls(self):
        return () if self.steering is None else self.steering.each()

    def keyframe_count(self, body=None):
        """The particles a keyframe for `body` (None: every particle) is sampled for."""
        return self.state.count if body is None else int(np.count_nonzero(self.state.body == body))

    def check_keyframe_body(self, body):
        """KeyframeError unless a keyframe for `body` (None: every particle) could be scheduled now."""
        from .keyframes.steering import check
        check(self, {} if self.steering is None else self.steering.controls, body)

    def steered_bodies(self):
        """The bodies keyframes are scheduled for (None among them: every particle)."""
        return set() if self.steering is None else self.steering.steered()

    def check_alpha(self, alpha):
        """ValueError unless set_alpha(alpha) would work (None: back to the scene's blend)."""
        if self.model.phases and alpha is not None:
            raise ValueError('alpha is per material in this scene (materials.<name>.alpha): a live alpha needs a '
                             'scene whose bodies share one material')
        blend.check_alpha(alpha, self.effects)

    def set_alpha(self, alpha):
        """Change equation 1's blend while running (None: the scene's weights again)."""
        self.check_alpha(alpha)
        blend.set_alpha(alpha, self.effects, self._alpha)

    def weights(self):
        """The weights in force of the effects that are blended (equation 1): effect name -> weight."""
        return blend.blended_weights(self.effects)

    def effect_names(self):
        return list(self.effects)

    @property
    def colliders(self):
        """The colliders effect (its commands, names and reports), or None when the scene has none."""
        return self.effects.get('colliders')

    def control_settings(self, keys=None):
        """The keyframe control parameters in force (only `keys`, if given)."""
        from .keyframes.keyframe import CONTROL
        controls = self._controls()
        params = controls[0].params if controls else \
            (self.scene.control or check_section({}, CONTROL, self.scene.source, 'control'))
        return Params(params) if keys is None else {k: params[k] for k in keys}

    def check_control(self, **changes):
        """The control parameters with `changes` applied, checked; SceneError or KeyframeError if invalid."""
        from .keyframes.keyframe import CONTROL, check_method
        merged = check_section({**self.control_settings(), **changes}, CONTROL, 'parameter', 'control')
        if self.steering is not None or 'method' in changes:
            check_method(merged.method, self._steerable() is not None)
        return merged

    def set_control(self, **changes):
        """Change keyframe control parameters (method, speed, beta, ...) while running."""
        merged = self.check_control(**changes)
        for control in self._controls():
            control.restart(merged)
        self.scene = replace(self.scene, control=merged)

    def control_pairing(self, pairing):
        """Pair keyframes sampled elsewhere (add_keyframe's `sampled`) through `pairing(source, target,
        principal) -> job with done() and result()`, instead of in the step (keyframes.worker.MeshWorker.pair)."""
        self._pairing = pairing
        for control in self._controls():
            control.pairing = pairing

    def keyframe_ids(self):
        return set() if self.steering is None else self.steering.ids()

    def keyframes_ahead(self):
        """The ids of the scheduled keyframes the bodies have yet to be steered to (their segment not over)."""
        return set() if self.steering is None else self.steering.ahead()

    def pairing_in_worker(self):
        """(keyframe, simulation time asked, job) of a pairing a next segment waits for, or None."""
        p = None if self.steering is None else self.steering.pending()
        return None if p is None else (p.entry.keyframe, p.asked, p.job)

    def keyframe_sampling(self):
        """Keyframe id -> the facts of its sampling (mesh volume, volume ratio, ...), for summaries."""
        return {} if self.steering is None else {e.keyframe.id: e.info for e in self.steering.ordered()}

    def keyframe_limits(self):
        """What a keyframe mesh may cost here (keyframes.sampling.Limits), from the control parameters."""
        from .keyframes.sampling import Limits
        p = self.control_settings()
        return Limits(p['max_faces'], p['min_volume_ratio'], p['max_volume_ratio'])

    def remove_keyframe(self, keyframe_id):
        if self.steering is None:
            from .keyframes.keyframe import KeyframeError
            raise KeyframeError(f'no keyframe {keyframe_id!r}; none is scheduled')
        self.steering.remove(keyframe_id)

    def clear_keyframes(self):
        if self.steering is not None:
            self.steering.clear()

    # -- stepping ---------------------------------------------------------------------------------
    def reorder(self, order):
        """Permute every per-particle array so that particle order[k] becomes k."""
        self.state.reorder(order)
        for effect in self.effects.values():
            effect.state_changed()
        for control in self._controls():
            control.state_changed()

    def step(self):
        """One output step, health-checked; returns its Frame.

        A failed check raises UnstableError with the report, or with
        guard.on_failure rollback first redoes the step from its start with
        2x, 4x ... the substeps, up to guard.max_retries times. A failure
        the keyframe control caused is not the scene's: unless
        `stop_on_keyframe_failure`, the keyframe being steered is taken off
        the schedule (a warning and a KeyframeReleased event say so) and
        the step is taken again without it. The first step builds the
        neighbour tables and clusters and pairs a keyframe due: told to the
        progress as a stage."""
        if self.state.step > 0:
            return self._step()
        with self.progress.stage(FIRST_STEP):
            return self._step()

    def prepare(self):
        """Take the first step's set-up before it: the particles reordered and a keyframe due from the start
        paired with the body (about half a second at 10k), so that a run whose clock starts at its first step (sim_node's
        real-time factor, the rates it reports) does not begin that far behind. The frames are those of a run
        that did not call it. Returns seconds (0 once the run has started)."""
        if self.state.step > 0 or self._reordered_at == 0:
            return 0.0
        start = time.perf_counter()
        with self.progress.stage(PREPARE):
            self._reorder_if_due()
            self._reordered_at = 0
            for control in self._controls():
                control.before_velocity()
        return time.perf_counter() - start

    def _spawns_due(self):
        """The scene's spawns whose time has come: done at the start of the first step at or after it."""
        spawns = self.scene.spawns
        while self._next_spawn < len(spawns) and spawns[self._next_spawn].time <= self.state.time + 1e-6 * self.dt:
            event = spawns[self._next_spawn]
            self._next_spawn += 1
            if event.body is not None:
                self.add_body(event.body)
            else:
                self.remove_body(event.remove)

    def _step(self):
        self._spawns_due()
        self._reorder_if_due()
        self.state.save()
        self._redone = 0
        report = self._checked_substeps()
        if report is not None and report['effect'] == 'keyframes' and not self.stop_on_keyframe_failure:
            self._restore()
            culprit = int(self.state.body[self.guard.worst]) if self.guard.worst >= 0 else None
            for control in self._controls():  # the one steering the particle that failed (any, if unknown)
                if culprit is None or control.body in (None, culprit):
                    control.drop_current(f'the step failed its health check with it ({describe(report)})')
            self._redone += 1
            report = self._checked_substeps()
        if report is not None:
            raise UnstableError(report)
        self._after_step()
        return self.frame(self._events())

    def _checked_substeps(self):
        """The step's substeps, redone with more of them while the scene's guard allows; None when the state
        passes the health check, else the failure's report (its effect diagnosed)."""
        retries = self.guard.params.max_retries if self.rollback else 0
        for attempt in range(retries + 1):
            self._substeps(2 ** attempt)
            report = self.guard.check(self.state, self.substep.count, self._bad_effect)
            if report is None:
                return None
            if attempt == retries:
                if report['effect'] is None:
                    report['effect'] = self._diagnose(self.guard.worst, 2 ** attempt)
                return report
            self._restore()
            self._redone += 1

    def step_unchecked(self):
        """One output step without the health check, its rollback or a Frame: what benchmarks time."""
        self._spawns_due()
        self._reorder_if_due()
        self._substeps(1)
        self._after_step()

    def _restore(self):
        self.state.restore()
        for effect in self.effects.values():
            effect.state_changed()

    def _after_step(self):
        """The keyframe controller's end of step (metrics, reached keyframes), timed."""
        if self.steering is not None:
            t0 = time.perf_counter()
            for control in self._controls():
                control.after_step()
            self.seconds['keyframe_metrics'] += time.perf_counter() - t0

    def _reorder_if_due(self):
        every = self.scene.reorder_every
        grid = self.substep.grid
        if grid is not None and every and self.state.step % every == 0 and self._reordered_at != self.state.step:
            t0 = time.perf_counter()
            grid.build(self.state.x)
            self.reorder(grid.order)
            self.seconds['neighbors'] += time.perf_counter() - t0

    def substeps_needed(self, vmax):
        """Substeps for the coming step (vmax: the largest speed now): time.substeps, or more if
        time.adaptive's limits ask for them."""
        limits, least = self.scene.time.adaptive, self.scene.time.substeps
        if limits is None:
            return least
        spacing = self.model.spacing
        h = self.dt
        if vmax > 0.0:
            h = min(h, limits.cfl * spacing / vmax)
        if limits.force is not None and self._max_accel[0] > 0.0:
            h = min(h, limits.force * math.sqrt(spacing / self._max_accel[0]))
        for effect in self.effects.values():
            h = min(h, effect.largest_substep(limits))
        if not h > 0.0:  # a non-finite speed: the check will catch it
            return max(least, limits.max_substeps)
        return max(least, int(min(limits.max_substeps, math.ceil(self.dt / h - 1e-9))))

    def _substeps(self, refine):
        """The substeps of one output step; `refine` multiplies their number (a retry)."""
        state, sub, dv = self.state, self.substep, self.dv
        speed = math.sqrt(_max_norm2(state.v))
        n = self.substeps_needed(speed) * refine
        h = self.dt / n
        sub.count, sub.h = n, h
        self._cfl = speed * h / self.model.spacing
        vmax = math.inf if self.scene.time.cfl is None else self.scene.time.cfl * self.model.spacing / h
        self._bad_effect = None
        controls = self._controls()
        for control in controls:
            control.before_velocity()
        t_start = state.time
        lap = Laps(self.seconds)
        for k in range(n):
            sub.index = k
            for control in controls:
                control.before_substep(sub)
            if sub.grid is not None:
                sub.grid.build(state.x)
            dv[:] = 0.0
            lap('neighbors')
            if self.sweeps is None:
                self._add_velocities(self.velocity_effects, lambda effect: effect.add_velocity(state, sub, dv), lap)
            else:
                self._add_velocities(self.forcing, lambda effect: effect.add_velocity(state, sub, dv), lap)
                self._relax(lap)
            if controls:
                before = self._watched_dv()
                for control in controls:
                    control.adjust_velocity(sub, dv)
                self._blame('keyframes', before)
                lap('keyframes')
            if self.scene.time.adaptive is not None:
                self._max_accel[0] = math.sqrt(_max_norm2(dv)) / h
            self._capped = _integrate(state.x, state.v, dv, h, vmax)
            lap('integrate')
            for name, effect in self.collision_effects:
                effect.collide(state, sub)
                lap(name)
            for _ in range(SETTLE if len(self.collision_effects) > 1 else 0):
                for name, effect in self.collision_effects:
                    effect.settle(state, sub)
                    lap(name)
            state.time = t_start + (k + 1) * h
        state.step += 1
        state.time = state.step * self.dt

    def _add_velocities(self, effects, call, lap):
        """call(effect) for each (name, effect), each checked for a non-finite dv, blamed and timed."""
        for name, effect in effects:
            before = self._watched_dv()
            call(effect)
            if self._bad_effect is None and not math.isfinite(_max_norm2(self.dv)):
                self._bad_effect = name
            self._blame(name, before)
            lap(name)

    def _relax(self, lap):
        """time.integrator sweeps: the relaxing effects take the substep's change so far (the forcing) into their
        sweeps; with none, the walls limit the velocity the change leaves (speculative contact) once."""
        state, sub, dv = self.state, self.substep, self.dv
        if self.relaxing:
            self._add_velocities(self.relaxing, lambda effect: effect.relax(state, sub, dv, self.sweeps,
                                                                           self._limit_velocity), lap)
            return
        np.add(state.v, dv, out=self._trial)
        self._limit_velocity(self._trial)
        np.subtract(self._trial, state.v, out=dv)

    def _limit_velocity(self, v):
        for _, effect in self.collision_effects:
            effect.limit_velocity(self.state, self.substep.h, v)

    def _watched_dv(self):
        return None if self._watch is None else self.dv[self._watch[0]].astype(np.float64)

    def _blame(self, name, before):
        if before is not None:
            change = float(np.linalg.norm(self.dv[self._watch[0]] - before))
            self._watch[1][name] = self._watch[1].get(name, 0.0) + change

    def _diagnose(self, particle, refine):
        """Run the failed step again from its start, summing each effect's velocity change
        on `particle`; the name of the largest (the state is left as that run ends)."""
        self._restore()
        self._watch = (particle, {})
        try:
            self._substeps(refine)
        finally:
            blame, self._watch = self._watch[1], None
        return max(blame, key=blame.get) if blame else None

    def _events(self):
        """What happened in the step just taken: the controller's events, and a Notice when the CFL number
        rises over cfl_warning."""
        events = [] if self.steering is None else self.steering.take_events()
        cfl, limit = self._cfl, self.cfl_warning
        if cfl > limit and not self._cfl_over:
            events.append(Notice('warning', f'CFL number {cfl:.2f} > {limit:g}: particles move over {limit:g} '
                                 'spacings a substep; the run may blow up (lower time.dt, or set time.cfl or '
                                 'time.adaptive)'))
        self._cfl_over = cfl > limit
        return tuple(events)

    def frame(self, events=()):
        """The current state as a Frame, particles in step-0 order."""
        state = self.state
        ordered = state.in_step0_order
        x, v, speed = np.empty_like(state.x), np.empty_like(state.v), np.empty(state.x.shape[0], dtype=np.float32)
        energy = _frame_arrays(state.ids, state.x, state.v, state.mass, x, v, speed)
        fields = {'speed': speed, 'body': ordered(state.body), 'material': ordered(self._labels[state.material])}
        for effect in self.effects.values():
            fields.update({k: ordered(a) for k, a in effect.fields().items()})
        metrics = {} if self.steering is None else self.steering.metrics()
        reports = {name: r for name, r in ((name, e.report()) for name, e in self.effects.items()) if r is not None}
        return Frame(state.step, state.time, x, v, fields, metrics, energy, self.substep.count, self._cfl,
                     self._capped, self._redone, events, reports, tuple(self.material_names))

    def warm_up(self, steps=2):
        """Compile (or load from numba's cache) every kernel this scene uses, on a tiny copy of it; returns
        seconds."""
        start = time.perf_counter()
        steps = tiny_copy_steps(self.scene, steps)
        cached = 'loading' if kernels_cached() else 'compiling (a first run; cached after)'
        with self.progress.stage(f'JIT warm-up: {cached} the kernels (steps of a tiny copy)', steps) as advance:
            tiny_copy(self.scene, steps, advance)
        return time.perf_counter() - start


def tiny_copy_steps(scene, steps=2):
    """Steps a warm-up takes: `steps`, or past the tiny copy's last keyframe (the control's arrival kernels run
    only near a keyframe's time)."""
    return max(steps, WARM_UP_KEYFRAME_STEPS * (len(scene.keyframes) + 1))


def _tiny_bodies(scene, bodies):
    """A box of 3 x 3 x 3 particles for each material of `bodies`, at the first body of that material."""
    kinds, index = materials.of_bodies(scene, bodies) if scene.material is not None else ((), [0])
    firsts = [bodies[index.index(k)] for k in range(max(1, len(kinds)))]
    return [Params(shape='box', center=body.center, velocity=body.velocity, size=(3 * scene.spacing,) * 3,
                   material=body.get('material')) for body in firsts]


def tiny_copy(scene, steps=None, advance=None):
    """A Simulation of the scene with its first body a box of 3 x 3 x 3 particles (one such box for each of
    its bodies' materials, each at the first body of that material), stepped `steps` times (None:
    tiny_copy_steps), what compiles the scene's kernels (the same types as the full scene's); advance(1) after
    each step. A spawned body of another material makes the run one of several materials: a second copy, with
    a box of its material too, compiles those kernels (a step of it is enough). The copy's
    keyframes are fitted to its volume (a mesh the size of the body is thousands of times the tiny one's, over
    control.max_volume_ratio), in their order, WARM_UP_KEYFRAME_STEPS steps apart from the start; those that
    address a body address the copy's one (its particles then gathered as any body's are)."""
    tiny = _tiny_bodies(scene, scene.bodies)
    spawned = _tiny_bodies(scene, [*scene.bodies, *(e.body for e in scene.spawns if e.body is not None)])
    if len(spawned) > len(tiny):
        Simulation(replace(scene, bodies=spawned, keyframes=[], spawns=())).step()
    ordered = sorted(scene.keyframes, key=lambda kf: kf.target_time(scene.time.dt))
    keyframes = [replace(kf, fit_volume=True, step=WARM_UP_KEYFRAME_STEPS * (k + 1), time=None,
                         body=None if kf.body is None else 0) for k, kf in enumerate(ordered)]
    sim = Simulation(replace(scene, bodies=tiny, keyframes=keyframes))
    for _ in range(tiny_copy_steps(scene) if steps is None else steps):
        sim.step()
        if advance is not None:
            advance(1)
    return sim
