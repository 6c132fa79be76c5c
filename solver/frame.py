"""What leaves the solver each step, and the only thing that does: the Frame and its events."""
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Frame:
    """One step's output, particles in their step-0 order (so index i is always
    the same particle). Arrays are float32 copies the caller may keep."""
    step: int
    time: float
    positions: np.ndarray   # (N, 3)
    velocities: np.ndarray  # (N, 3)
    fields: dict = field(default_factory=dict)   # name -> (N,) or (N, 3) per-particle values
    metrics: dict = field(default_factory=dict)  # keyframe error: keyframe, rms, rms_spacings, chamfer, ...
    kinetic_energy: float = 0.0                  # J
    substeps: int = 1                            # taken in this step
    cfl_number: float = 0.0                      # largest speed at the step's start x substep / spacing
    capped: int = 0                              # speeds capped by time.cfl in the last substep
    redone: int = 0                              # times the step was rolled back and taken again
    events: tuple = ()                           # KeyframeStarted, KeyframeReached, KeyframeReleased, Notice
    reports: dict = field(default_factory=dict)  # effect name -> what it tells of the step (colliders: wrenches)
    materials: tuple = ('scene',)                # the names of fields['material']'s values, by value

    @property
    def count(self):
        return self.positions.shape[0]

    def is_finite(self):
        return bool(np.isfinite(self.positions).all() and np.isfinite(self.velocities).all())


def _with_body(fields, body):
    """An event's fields, with the body it is about when it steers one (not every particle)."""
    return fields if body is None else {**fields, 'body': body}


@dataclass(frozen=True)
class KeyframeStarted:
    """The segment toward a keyframe began this step (the body is paired with the keyframe's particles)."""
    id: str
    target_time: float
    mesh: str
    scale: float
    position: tuple       # where the keyframe particles' centroid was put, m
    orientation: tuple    # quaternion w, x, y, z
    targets: np.ndarray   # (N, 3) the particle each body particle is steered to, in step-0 order
    outline: tuple        # (vertices, faces) of the mesh to draw, in its centred frame, or None
    info: dict            # the sampling's facts (mesh_volume, volume_ratio, ...)
    # where the mesh file itself, as stored, goes to lie on the targets (turned by `orientation`, scaled by
    # `mesh_scale`, its origin at `mesh_position`): what a viewer that loads the file (a Marker) draws
    mesh_position: tuple
    body: object = None   # the index of the body steered (targets are its particles'), None: every particle
    kind = 'keyframe_started'

    @property
    def mesh_scale(self):
        """The file's scale onto the targets (the keyframe's, fit_volume's included), from the sampling."""
        return self.info['scale_used']

    def fields(self):
        """The JSON-able facts, for a status message."""
        out = {'id': self.id, 'target_time': self.target_time, 'mesh': self.mesh, 'scale': self.scale,
               'orientation': list(self.orientation), 'mesh_volume': self.info.get('mesh_volume')}
        return _with_body(out, self.body)


@dataclass(frozen=True)
class KeyframeReached:
    """The step at a keyframe's target time (or, for one whose turn came after it, the first step steered
    toward it), and how close the body came."""
    keyframe: str
    step: int
    time: float
    rms: float             # m, to the paired particles
    rms_spacings: float
    chamfer: float         # m, pairing-free
    chamfer_spacings: float
    body: object = None    # the index of the body steered, None: every particle
    kind = 'keyframe_reached'

    def fields(self):
        out = {'keyframe': self.keyframe, 'step': self.step, 'time': self.time, 'rms': self.rms,
               'rms_spacings': self.rms_spacings, 'chamfer': self.chamfer, 'chamfer_spacings': self.chamfer_spacings}
        return _with_body(out, self.body)


@dataclass(frozen=True)
class KeyframeReleased:
    """The body is no longer steered toward a keyframe it had started on (removed, cleared, or released after
    the last keyframe): whoever draws the target takes it away."""
    id: str
    reason: str
    body: object = None   # the index of the body it steered, None: every particle
    kind = 'keyframe_released'

    def fields(self):
        out = {'id': self.id, 'reason': self.reason}
        return _with_body(out, self.body)


@dataclass(frozen=True)
class Notice:
    """Something the user should know: kind 'keyframe_late' (its pairing came back after its target time, or
    the control's bounds cannot bring the body there by then), 'keyframe_unreachable' (not within
    control.max_lateness either), 'keyframe_reached_late' (a late keyframe reached after all), or 'warning'
    (a CFL number over its limit, a pairing done in the step after the worker failed, a keyframe released
    because a step failed its health check with it). `details`: figures that go with it (distance left,
    expected lateness, RMS)."""
    kind: str
    reason: str
    id: str = None
    target_time: float = None
    details: dict = None

    def fields(self):
        out = {k: v for k, v in (('id', self.id), ('target_time', self.target_time), ('reason', self.reason))
               if v is not None}
        return {**out, **(self.details or {})}


def describe_reached(hit):
    """One line for a keyframe_reached event's fields (KeyframeReached.fields(), or its status JSON)."""
    chamfer = hit.get('chamfer_spacings')
    return (f"keyframe {hit['keyframe']!r} at step {hit['step']} ({hit['time']:.3f} s): RMS "
            f"{hit['rms_spacings']:.2f} spacings" + (f', Chamfer {chamfer:.2f} spacings' if chamfer is not None else ''))


def describe_notice(notice):
    """One line for a notice's fields (Notice.fields() with its kind, or its status JSON)."""
    about = f" {notice['id']!r}" if notice.get('id') is not None else ''
    return f"{notice['kind']}{about}: {notice['reason']}"
