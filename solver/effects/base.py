"""The effect interface and its defaults, so that an effect states only what it does.

The simulation asks these hooks instead of knowing effects by name: a new
effect is one module (PARAMS and Effect) and its registry line."""
import math


class EffectBase:
    # Effect(params, model, weight, dt): its block, the Model, its weight, the output step (s)
    stage = 'velocity'        # 'velocity': add_velocity(state, substep, dv); 'collision': collide(state, substep)
    blend = None              # blend.VISCOUS or blend.ELASTIC: weighted by alpha in equation 1, else weight 1
    needs_neighbors = False   # reads substep.grid, the step's shared NeighborGrid (then defines `support`, m)
    steers_reference = False  # has steer_reference(target, s): the keyframe method `reference` moves its shape
    collision_order = 0       # collision effects act in this order each substep (then in the scene's)
    relaxes = False           # time.integrator sweeps: relax(state, substep, dv, sweeps, limit) replaces add_velocity
    kernel_modules = None     # stems of the modules holding its @njit kernels (None: its own), for footprint
    step_us = 0.0             # its step's cost per particle and substep, microseconds, for footprint's estimate

    @staticmethod
    def check(params, source):
        """Checks that span several keys of the effect's block (SceneError); the schema checks each key."""

    @staticmethod
    def footprint(params, spacing, dt, sweeps, keyframes):
        """What the effect allocates per particle (footprint.Part list), for the estimate before a build:
        its block, the spacing, the output step, time.sweeps (None: explicit) and whether keyframes steer."""
        return []

    @staticmethod
    def support_of(params, spacing):
        """With needs_neighbors: the support (m) the effect will ask of the shared NeighborGrid."""
        raise NotImplementedError

    @staticmethod
    def particle_mass(params, spacing, density):
        """The particle mass this effect needs for the rest density (kg), or None: no calibration."""
        return None

    def kept(self):
        """The arrays (state.Kept) this effect keeps between steps; the State reorders, saves and restores them."""
        return []

    def state_changed(self):
        """The particles were reordered or a step was rolled back: drop what was derived from their order."""

    def carry(self, old):
        """Take over from `old`, this effect in the run before its bodies changed (solver.spawn), what it keeps
        besides the State's arrays: its weight, if it has one (a live alpha may have changed it)."""
        if hasattr(old, 'weight'):
            self.weight = old.weight

    def prepare_sweeps(self, sweeps):
        """time.integrator sweeps, `sweeps` a substep: allocate what relax() needs, once, before the first step."""

    def settle(self, state, substep):
        """Collision effects, after every one has collided in a substep: put the particles out again (walls and
        colliders alternate SETTLE times, so that a particle one pushes into another is pushed back)."""

    def limit_velocity(self, state, h, v):
        """Collision effects, time.integrator sweeps: change v (N x 3, float64, in place) so that no particle
        ends a substep of h behind a wall, as the contact would leave it (speculative contact)."""

    def largest_substep(self, adaptive):
        """The longest substep (s) this effect is stable at, under time.adaptive's limits (`adaptive`)."""
        return math.inf

    def bounds(self):
        """(lo, hi) corners of a box this effect keeps the particles in, or None."""
        return None

    def report(self):
        """What the effect tells about the step just taken beyond per-particle fields (Frame.reports), or None."""
        return None

    def fields(self):
        """Per-particle outputs for the Frame: name -> (N,) array, in the current particle order."""
        return {}

    def profile(self, state, substep, dv):
        """(label, calls, 'substep' or 'step', zero-argument callable) for each kernel: how often a substep
        (or an output step) calls it, for bench/profile_step."""
        call = (lambda: self.add_velocity(state, substep, dv)) if self.stage == 'velocity' else \
            (lambda: self.collide(state, substep))
        return [('', 1, 'substep', call)]
