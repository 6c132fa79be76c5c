"""What a keyframe is, how it is checked, and its scene-file blocks
(`keyframes:` and `control:`); kept apart from the kernels, so that
validating a scene imports no keyframe machinery."""
import math
from dataclasses import dataclass

import numpy as np

from ..rates import time_of_share
from ..schema import Field, Section

METHODS = ('direct', 'blend', 'reference', 'none')

CONTROL = Section('keyframe control: how the body is steered toward its keyframes', {
    'method': Field('choice', 'direct (eq. 2), blend (eq. 3, method i), reference (eq. 4, method ii), or '
                    'none (pair and measure only: the uncontrolled baseline); a keyframe may override it',
                    'reference', choices=METHODS),
    'speed': Field('float', 'k of equation 2: speed toward the keyframe particle, m/s (direct, blend)', 0.2,
                   low=0.0, open_low=True, high=100.0, tested=(0.01, 10.0)),
    'beta': Field('float', 'equation 3: share of the viscoelastic velocity (blend)', 0.3, low=0.0, high=1.0,
                  tested=(0.0, 1.0)),
    'after_last': Field('choice', 'after the last keyframe: hold it, or release the body', 'hold',
                        choices=('hold', 'release')),
    'steer_pose': Field('bool', 'reference: also steer the centroid and orientation to the keyframe pose',
                        True),
    'pose_time': Field('float', 'reference: time constant of the correction of the pose velocity error, s (a '
                       'substep h corrects 1 - exp(-h / pose_time) of it), ramped in as s^2 over the segment',
                       0.0189824, low=0.0, open_low=True, high=10.0, tested=(0.002, 0.2)),
    'arrival': Field('choice', 'reference: on_time steers the shape and pose in the last arrival_window so that '
                     'the body reaches the keyframe at its time, at rest, and holds it against gravity; paper: '
                     'equation 4 and the pose steering alone', 'on_time', choices=('on_time', 'paper')),
    'liveliness': Field('float', 'on_time: one dial from arriving exactly and at rest (0) to equation 4 alone (1, as '
                        'arrival: paper): toward 0.5 the reference and the pose are steered later (the fall and '
                        'the impact left to the physics), the body arrives with its own motion and the hold rings '
                        'longer; from 0.5 to 1 the on-time steering fades out (config/scenes/default.yaml: 0.5)', 0.0, low=0.0, high=1.0,
                        tested=(0.0, 1.0)),
    'arrival_window': Field('float', 'on_time: the shape steering ramps in (as the square of the time spent in '
                            'it) over this long before each keyframe, s; longer follows more surely, shorter '
                            'leaves more of the motion free', 0.2, low=0.0, high=10.0, tested=(0.02, 1.0)),
    'shape_time': Field('float', "on_time: time constant of the pull of the body's internal velocity toward the "
                        'one that arrives at rest on time, s (a substep h applies 1 - exp(-h / shape_time) of it '
                        'at full ramp)', 0.01, low=0.0, open_low=True, high=10.0, tested=(0.002, 0.2)),
    'hold_period': Field('float', 'on_time, after_last hold: period of the spring that holds the keyframe shape, '
                         's (shorter holds it more stiffly)', 0.28, low=0.05, high=100.0, tested=(0.05, 2.0)),
    'hold_damping': Field('float', "on_time, after_last hold: that spring's damping ratio (1: no jiggle)",
                          0.022, low=0.0, open_low=True, high=10.0, tested=(0.005, 2.0)),
    'max_speed': Field('float', 'the fastest the control moves any particle, m/s (and never over half of '
                       "guard.max_speed): a keyframe that needs more is reached late, at this speed; 3 m/s is about "
                       'the speed of a slime dropped from 0.45 m', 3.0, low=0.0, open_low=True, high=1000.0,
                       tested=(0.05, 6.0)),
    'max_acceleration': Field('float', "the largest change per second the control makes to any particle's "
                              'velocity, m/s^2 (98.1: 10 g)', 98.1, low=0.0, open_low=True, high=1e6,
                              tested=(1.0, 1000.0)),
    'late': Field('choice', 'a keyframe that max_speed and max_acceleration cannot reach by its time (a '
                  'keyframe_late notice when that is known): continue steers it past its time until the RMS is '
                  'within reach_tolerance or max_lateness has passed; release moves on at its time',
                  'continue', choices=('continue', 'release')),
    'max_lateness': Field('float', 'late continue: the longest a late keyframe is steered past its time, s (then '
                          'a keyframe_unreachable notice and the schedule moves on)', 1.0, low=0.0, high=1e6,
                          tested=(0.0, 5.0)),
    'reach_tolerance': Field('float', 'late continue: a late keyframe counts as reached once the RMS to it is '
                             'within this many spacings', 0.5, low=0.0, open_low=True, high=100.0,
                             tested=(0.1, 2.0)),
    'principal_axes': Field('bool', 'correspondence: also align principal axes before pairing', False),
    'max_faces': Field('int', 'largest keyframe mesh accepted, in triangles', 500000, low=1),
    'min_volume_ratio': Field('float', "smallest keyframe volume accepted, as a share of the body's (flat, "
                              'collinear and tiny meshes are refused)', 0.01, low=0.0, open_low=True),
    'max_volume_ratio': Field('float', "largest keyframe volume accepted, as a multiple of the body's", 1000.0,
                              low=1.0),
    'chamfer_every': Field('int', 'measure the Chamfer distance every this many steps (and at every '
                           'keyframe step); RMS is measured every step', 10, low=1),
})

RETIRED = {'pose_gain': ('pose_time', 's', lambda block, dt, weight: time_of_share(block['pose_gain'], dt))}

KEYFRAME = Section('a keyframe: a mesh and the time the body should take its shape', {
    'id': Field('str', 'name; adding a keyframe with the same id replaces it', None, nullable=True),
    'mesh': Field('str', 'mesh file (STL, OBJ, PLY, GLB, OFF), relative to the scene file'),
    'step': Field('int', 'target step index (give step or time)', None, low=1, nullable=True),
    'time': Field('float', 'target simulation time, s (give step or time)', None, low=0.0, open_low=True,
                  nullable=True),
    'position': Field('vec3', "where the keyframe particles' centroid goes, m (null: the body's centre of "
                      'mass when the keyframe starts)', None, nullable=True),
    'orientation': Field('vec4', 'rotation of the mesh, quaternion [w, x, y, z]', (1.0, 0.0, 0.0, 0.0)),
    'scale': Field('float', 'uniform scale of the mesh', 1.0, low=0.0, open_low=True),
    'fit_volume': Field('bool', "scale the mesh so its volume equals the body's", False),
    'method': Field('choice', 'override control.method for this keyframe', None, choices=METHODS,
                    nullable=True),
    'body': Field('int', 'the body it steers, by its index in bodies (0: the first); the others move freely '
                  'meanwhile (null: every particle of the run, as one body; not beside keyframes with a body)',
                  None, low=0, nullable=True),
})


class KeyframeError(ValueError):
    """A keyframe cannot be used; the message names the problem and the way out."""


@dataclass(frozen=True)
class Keyframe:
    id: str
    mesh: str
    step: int = None
    time: float = None
    position: tuple = None          # None: the body's centre of mass when the keyframe starts
    orientation: tuple = (1.0, 0.0, 0.0, 0.0)
    scale: float = 1.0
    fit_volume: bool = False        # scale the mesh so its volume equals the body's
    method: str = None              # None: the scene's control.method
    body: int = None                # the index of the body it steers; None: every particle

    def target_time(self, dt):
        return self.time if self.time is not None else self.step * dt

    def target_step(self, dt):
        """The output step at whose end the body should have the shape: the nearest to the target time (a
        time halfway between two steps goes to the earlier one)."""
        return self.step if self.step is not None else math.floor(self.time / dt + 0.5 - 1e-9)


def check_method(method, steerable):
    """KeyframeError unless `method` can run; `steerable`: an effect with a steerable reference runs
    (Effect.steers_reference, with a weight above 0)."""
    if method == 'reference' and not steerable:
        raise KeyframeError('method reference moves the shape-matching reference, but no effect with a '
                            'steerable reference runs here (shape_matching not listed, or alpha is 1); '
                            'add it, or use method direct or blend')


def passed(kf, now, dt):
    """Whether the keyframe's target time is no longer ahead of simulation time `now` (half a step's margin:
    a keyframe due within it could take no step toward its shape)."""
    return kf.target_time(dt) <= now + 0.5 * dt


def check(kf, now, dt):
    """Raise KeyframeError if the keyframe cannot be scheduled at simulation time `now`."""
    if (kf.step is None) == (kf.time is None):
        raise KeyframeError(f'keyframe {kf.id!r}: give exactly one of step or time')
    if kf.step is not None and (not isinstance(kf.step, (int, np.integer)) or isinstance(kf.step, bool)):
        raise KeyframeError(f'keyframe {kf.id!r}: step must be an integer, got {kf.step!r}')
    t = kf.target_time(dt)
    if not math.isfinite(t):
        raise KeyframeError(f'keyframe {kf.id!r}: target time {t!r} is not finite')
    if passed(kf, now, dt):
        raise KeyframeError(f'keyframe {kf.id!r}: target time {t:.6g} s is not after the current time '
                            f'{now:.6g} s; give a later step or time')
    numbers = list(kf.orientation) + [kf.scale] + list(kf.position or ())
    if not all(isinstance(v, (int, float, np.floating, np.integer)) and math.isfinite(v) for v in numbers):
        raise KeyframeError(f'keyframe {kf.id!r}: pose and scale must be finite numbers')
    if kf.position is not None and len(kf.position) != 3:
        raise KeyframeError(f'keyframe {kf.id!r}: position needs 3 numbers')
    if len(kf.orientation) != 4 or np.linalg.norm(kf.orientation) < 1e-9:
        raise KeyframeError(f'keyframe {kf.id!r}: orientation must be a non-zero quaternion [w, x, y, z]')
    if kf.scale <= 0.0:
        raise KeyframeError(f'keyframe {kf.id!r}: scale must be positive, got {kf.scale}')
    if kf.method is not None and kf.method not in METHODS:
        raise KeyframeError(f"keyframe {kf.id!r}: method {kf.method!r} is not one of {', '.join(METHODS)}")
