"""The keyframe controllers of one simulation: one per body its keyframes address (Keyframe.body), or one for
every particle of the run (body None, the default: today's single-body behaviour). The two kinds never run
together, since both would steer the same particles. The simulation calls this as it would one controller."""
from dataclasses import replace

from ..frame import KeyframeReleased, Notice
from .control import Controller
from .keyframe import KeyframeError

# what a controller carried to a rebuilt run gets new: what belongs to the run and its State (the arrays are
# copied for the particles that stay); everything else, its schedule and where it is in it, goes on as it was
BOUND = {'model', 'state', 'members', 'steerable', 'pairing', 'targets', 'aims', 'dv_physics', 'pose', 'push',
         'quat', 'rot', 'agreement'}


def check(sim, controls, body):
    """KeyframeError unless a keyframe for `body` can be scheduled in `sim` now, beside its `controls` (body ->
    Controller): the body exists, and keyframes of the other kind (with a body / for every particle) are not
    scheduled."""
    if body is not None and not 0 <= body < len(sim.scene.bodies):
        raise KeyframeError(f'body {body} does not exist: the run has bodies 0 to {len(sim.scene.bodies) - 1}')
    busy = [k for k, c in controls.items() if (k is None) != (body is None) and c.busy()]
    if busy:
        ids = sorted(i for k in busy for i in controls[k].schedule.ids())
        steered = 'every particle' if body is not None else f'bod{"y" if len(busy) == 1 else "ies"} ' + \
            ', '.join(str(k) for k in sorted(busy))
        raise KeyframeError(f'keyframes for {steered} are scheduled ({", ".join(map(repr, ids))}): a keyframe for '
                            f'{"every particle" if body is None else f"body {body}"} would steer the same '
                            'particles; delete those first, or give every keyframe a body')


class Steering:
    """Controllers by body (None: every particle), made when a keyframe first addresses their body."""

    def __init__(self):
        self.controls = {}  # holds no simulation: a kept start (Simulation.keep_start) copies this, not the run
        self.events = []  # of controllers dropped with their body

    def _controller(self, sim, body):
        check(sim, self.controls, body)
        if body not in self.controls:
            control = Controller(sim.control_settings(), sim.model, sim.state, sim.dt, sim.keyframe_limits(),
                                 sim._steerable(), sim.guard.max_speed, body)
            control.pairing = sim._pairing
            walls = sim.effects.get('boundary')
            control.walls = None if walls is None else (walls.points, walls.normals)
            self.controls[body] = control
        return self.controls[body]

    def add(self, sim, kf, sampled=None, advance=None):
        """Schedule `kf` with its body's controller in `sim` (a keyframe of the same id elsewhere is replaced)."""
        control = self._controller(sim, kf.body)
        info = control.add(kf, sampled, advance)
        for other in self.controls.values():
            if other is not control and kf.id in other.schedule.ids():
                other.remove(kf.id)
        return info

    def remove(self, kf_id):
        for control in self.controls.values():
            if kf_id in control.schedule.ids():
                return control.remove(kf_id)
        listed = ', '.join(sorted(self.ids())) or 'none'
        raise KeyframeError(f'no keyframe {kf_id!r}; scheduled: {listed}')

    def clear(self):
        for control in self.controls.values():
            control.clear()

    def ids(self):
        return set().union(*(c.schedule.ids() for c in self.controls.values()))

    def ahead(self):
        return set().union(*(c.ahead() for c in self.controls.values()))

    def pending(self):
        return next((c.pending for c in self.controls.values() if c.pending is not None), None)

    def ordered(self):
        return [e for c in self.controls.values() for e in c.schedule.ordered()]

    def steered(self):
        """The bodies whose keyframes are scheduled or paired (None among them: every particle)."""
        return {k for k, c in self.controls.items() if c.busy()}

    def each(self):
        return list(self.controls.values())

    def take_events(self):
        events, self.events = self.events, []
        for control in self.controls.values():
            events += control.events
            control.events = []
        return events

    def metrics(self):
        """The controller's metrics; with several, the lowest-numbered body's and `bodies`: each one's."""
        measured = {k: c.metrics for k, c in self.controls.items() if c.metrics}
        if len(self.controls) == 1:
            return dict(next(iter(measured.values()), {}))
        if not measured:
            return {}
        first = min(measured, key=lambda k: -1 if k is None else k)
        return {**measured[first], 'bodies': {k: dict(m) for k, m in measured.items()}}


def carry(old, new, index, slots, rank):
    """Move old's keyframe controllers to `new`, old rebuilt with other bodies (solver.spawn): `index` maps the
    old index of each body that stays to its new one, `slots` are old's slots of the particles that stay (new's
    first ones, in that order), `rank` maps an old step-0 index to the new one. A body's controller goes on
    as it was; one whose body is gone is dropped, its keyframes with it (told in the next frame)."""
    new.steering = Steering()
    new.seconds.update(keyframes=0.0, keyframe_metrics=0.0)
    kept = len(slots)
    for body, control in old.steering.controls.items():
        if body is None or body not in index:
            if body is not None and control.busy():
                ids = sorted(control.schedule.ids())
                if control.current is not None:
                    new.steering.events.append(KeyframeReleased(control.current.entry.keyframe.id,
                                                                f'body {body} was removed', body))
                new.steering.events.append(Notice('warning', f'body {body} was removed: its keyframes '
                                                  f'{", ".join(map(repr, ids))} are dropped with it'))
            continue  # every particle's (refused while busy): made again by the next keyframe
        moved = new.steering.controls[index[body]] = Controller(
            control.params, new.model, new.state, new.dt, control.schedule.limits, new._steerable(),
            new.guard.max_speed, index[body])
        moved.__dict__.update({name: value for name, value in control.__dict__.items() if name not in BOUND})
        for entry in moved.schedule.ordered():  # the keyframes name their body by its new index
            entry.keyframe = replace(entry.keyframe, body=index[body])
        moved.pairing = new._pairing
        if moved.pending is not None:  # its particles' step-0 indices are renumbered
            moved.pending = replace(moved.pending, ids=rank[moved.pending.ids])
        moved.targets[:kept] = control.targets[slots]
        moved.quat[:], moved.agreement[:], moved.rot[:] = control.quat, control.agreement, control.rot
        moved.state_changed()  # its aims from the targets carried
    new.steering.events += old.steering.events
