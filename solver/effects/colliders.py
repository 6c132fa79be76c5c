"""Rigid colliders: shapes the slime cannot enter, moved by a timed pose list or by other nodes, with
friction, adhesion and the force the slime pushes back with.

After each substep's move every collider takes a contact pass (colliders/contact.py) at its pose of that
moment; a collider that moves further in a substep than half its half thickness (or half a spacing) takes
that move in several passes, so that it cannot jump over particles. With several colliders the passes are
repeated (`passes`), so a particle squeezed between two is pushed out of both. The momentum each pass gives
the particles is summed per collider; the wrench on the collider over the step is minus that over dt, about
the collider's origin. Within a step a collider goes from its pose at the step's start to its next pose at
a constant velocity (colliders/motion.py): the next pose is the scene's path at the step's end, a step toward
a commanded pose (at command_speed at most), or the last pose moved on by a commanded twist."""
import math
import os
import re
from dataclasses import dataclass

import numpy as np

from .base import EffectBase
from ..parts import Part
from ..colliders import contact, motion
from ..colliders.shapes import KINDS, MESH, NEEDS, PLANE, bounding_radius, dimensions, thinnest
from ..rotation import rotation_matrix
from ..schema import Field, SceneError, Section
from ..state import Kept

NAME = re.compile(r'[A-Za-z][A-Za-z0-9_]*')
IDENTITY = (1.0, 0.0, 0.0, 0.0)
MAX_MOVES = 64  # most contact passes one collider's move takes in a substep

POSE = Section('a pose at a time', {
    'time': Field('float', 'simulated time, s', low=0.0),
    'position': Field('vec3', 'where the collider\'s origin is, m'),
    'orientation': Field('vec4', 'its rotation, quaternion [w, x, y, z]', (1.0, 0.0, 0.0, 0.0)),
})
SHAPE = Section('a rigid collider', {
    'name': Field('str', 'its name: its topics and its log entries use it'),
    'shape': Field('choice', 'capsules and cylinders lie along the local z axis; a plane keeps particles on the '
                   'local +z side of its origin', choices=tuple(KINDS)),
    'radius': Field('float', 'sphere, capsule, cylinder: radius, m', None, low=0.0, open_low=True, nullable=True),
    'size': Field('vec3', 'box: edge lengths, m', None, low=0.0, open_low=True, nullable=True),
    'length': Field('float', "capsule: distance between its caps' centres; cylinder: height, m", None,
                    low=0.0, open_low=True, nullable=True),
    'mesh': Field('str', 'mesh: a watertight mesh file, relative to the scene file (its distance field is built '
                  'once, at load)', None, nullable=True),
    'scale': Field('float', 'mesh: uniform scale of the file (unset: 1)', None, low=0.0, open_low=True,
                   nullable=True),
    'position': Field('vec3', 'its origin at the start, m (unset: [0, 0, 0]; a collider with a path starts on it)',
                      None, nullable=True),
    'orientation': Field('vec4', 'its rotation at the start, quaternion [w, x, y, z] (unset: [1, 0, 0, 0])', None,
                         nullable=True),
    'path': Field('list', 'timed poses it follows (position linearly, rotation by slerp; held before the first '
                  'and after the last); empty: it stays put or follows the poses it is sent', [], item=POSE),
    'friction': Field('float', 'Coulomb friction coefficient mu against the slime', 0.5, low=0.0, high=10.0),
    'adhesion': Field('float', 'how sticky it is: the pull a contact holds per unit area, Pa (0: none)', 0.0,
                      low=0.0, high=1e6),
})
PARAMS = Section('rigid colliders the slime cannot enter', {
    'shapes': Field('list', 'the colliders, each a mapping with a name and a shape', item=SHAPE),
    'passes': Field('int', 'contact passes over all colliders per substep when there are several (a particle '
                    'pinched between two is pushed out of both)', 2, low=1, high=16),
    'adhesion_range': Field('float', 'adhesion holds particles within this many spacings of a surface', 0.5,
                            low=0.0, high=4.0),
    'max_jump': Field('float', 'a commanded pose further than this from the collider (m, in one step) is refused; '
                      'a path that goes further in a step puts the collider there (particles inside are pushed '
                      'out, not flung at the jump\'s speed)', 0.2, low=0.0, open_low=True),
    'command_speed': Field('float', 'a commanded pose is approached at most this fast, m/s (over several steps if '
                           'further than a step at this speed)', 2.0, low=0.0, open_low=True),
    'command_turn_rate': Field('float', 'and turned to at most this fast; a commanded twist turning faster is '
                               'refused, rad/s', 20.0, low=0.0, open_low=True),
    'mesh_cell': Field('float', "mesh colliders: the distance field's cell, in spacings", 0.5, low=0.05, high=4.0),
    'max_faces': Field('int', 'mesh colliders: largest mesh accepted, in triangles', 500000, low=1),
})


class ColliderError(ValueError):
    """A commanded pose or twist that cannot be used; the collider stays as it was."""


@dataclass(frozen=True)
class ColliderReport:
    """One collider after a step: its pose and velocity, the wrench the slime put on it over the step (force N,
    torque N m about its origin, world frame), the particles it touched and how deep any was left inside."""
    name: str
    position: tuple
    orientation: tuple
    linear: tuple
    angular: tuple
    force: tuple
    torque: tuple
    touched: int        # the most particles one contact pass of the step pushed
    penetration: float  # m, deepest a particle was left inside at the end of a substep
    deepest: float      # m, deepest a particle came before it was put back


def _mesh_base(source):
    return os.path.dirname(os.path.abspath(source)) if os.path.isfile(source) else os.getcwd()


def _check_shape(item, k, base, source):
    where = f'{source}: effects.colliders.shapes[{k}]'
    needed = NEEDS[item.shape]
    for key in ('radius', 'size', 'length', 'mesh'):
        if key in needed and item[key] is None:
            raise SceneError(f'{where}.{key}: a {item.shape} needs {", ".join(needed)}')
        if key not in needed and item[key] is not None:
            raise SceneError(f'{where}.{key}: a {item.shape} does not take {key} (it takes '
                             f'{", ".join(needed) or "no dimensions"})')
    if item.scale is not None and item.shape != 'mesh':
        raise SceneError(f'{where}.scale: only a mesh takes a scale; give a {item.shape} its size by '
                         f'{", ".join(needed) or "its pose alone"}')
    if item.path and (item.position is not None or item.orientation is not None):
        raise SceneError(f'{where}: a collider with a path starts at its first pose; drop position and '
                         'orientation (or put them in the path at time 0)')
    if item.mesh is not None and not os.path.isfile(os.path.join(base, item.mesh)):
        raise SceneError(f'{where}.mesh: {item.mesh!r} does not exist (looked for {os.path.join(base, item.mesh)}; '
                         'paths are relative to the scene file)')
    try:
        motion.unit_quaternion(item.orientation if item.orientation is not None else IDENTITY)
        for j, pose in enumerate(item.path):
            motion.unit_quaternion(pose.orientation, f'path[{j}].orientation')
    except ValueError as exc:
        raise SceneError(f'{where}: {exc}') from None
    times = [pose.time for pose in item.path]
    if any(b <= a for a, b in zip(times, times[1:])):
        raise SceneError(f'{where}.path: times {times} must increase strictly')


class Collider:
    """One collider's geometry, its pose list (if any) and its field (meshes)."""

    def __init__(self, item, base, spacing, params):
        self.name, self.shape = item.name, item.shape
        self.kind = KINDS[item.shape]
        self.dims = dimensions(item)
        self.friction, self.adhesion = item.friction, item.adhesion
        self.grid, self.origin, self.inv_cell = contact.EMPTY_GRID, np.zeros(3), 1.0
        self.mesh = None
        if self.kind == MESH:
            self._load_mesh(os.path.join(base, item.mesh), item.scale if item.scale is not None else 1.0, spacing,
                            params)
        else:
            self.radius = bounding_radius(self.kind, self.dims)
            self.half_thickness = thinnest(self.kind, self.dims)
        self.start = (np.asarray(item.position if item.position is not None else (0.0, 0.0, 0.0), np.float64),
                      motion.unit_quaternion(item.orientation if item.orientation is not None else IDENTITY))
        self.path = None
        if item.path:
            self.path = (np.array([p.time for p in item.path]), np.array([p.position for p in item.path], np.float64),
                         np.array([motion.unit_quaternion(p.orientation) for p in item.path]))
            self.start = motion.on_path(*self.path, 0.0)

    def _load_mesh(self, path, scale, spacing, params):
        from ..colliders import sdf
        from ..keyframes.keyframe import KeyframeError
        from ..keyframes.mesh_files import load_mesh
        try:
            mesh = load_mesh(path, params.max_faces)
        except KeyframeError as exc:
            raise SceneError(f'effects.colliders: {self.name}: {exc}') from None
        vertices = np.asarray(mesh.vertices, dtype=np.float64) * scale
        faces = np.asarray(mesh.faces, dtype=np.int64)
        cell = params.mesh_cell * spacing
        try:
            field = sdf.build(vertices, faces, cell, 2.0 * spacing + params.adhesion_range * spacing)
        except ValueError as exc:
            raise SceneError(f'effects.colliders: {self.name}: {exc}') from None
        self.mesh = (path, scale)  # what describe() tells a viewer
        self.grid, self.origin, self.inv_cell = field.values, field.origin, 1.0 / field.cell
        self.radius = field.radius  # no point further from its origin than its furthest vertex is inside
        self.half_thickness = cell

    def describe(self):
        """What a viewer needs to draw it: name, shape, dimensions (the scene's keys) and a mesh's file."""
        out = {'name': self.name, 'shape': self.shape}
        if self.kind == MESH:
            out.update(mesh=self.mesh[0], scale=self.mesh[1])
        elif self.kind != PLANE:
            out['dimensions'] = self.dims.tolist()
        return out


class Effect(EffectBase):
    stage = 'collision'
    kernel_modules = ('contact', 'shapes')  # solver/colliders/ holds its kernels (sdf's only for a mesh)
    collision_order = 1  # after the walls: a particle pinched against the floor ends outside the collider
    step_us = 0.08  # bench/bench_colliders.py: 2-4% of the 10k default's step

    @staticmethod
    def footprint(params, spacing, dt, sweeps, keyframes):
        return [Part('contact impulses, depths, candidate lists', 24 + 8 + 8 + 8)]

    def __init__(self, params, model, weight, dt):
        self.items = [Collider(item, model.base_dir, model.spacing, params) for item in params.shapes]
        self.index = {c.name: k for k, c in enumerate(self.items)}
        self.dt, self.spacing = dt, model.spacing
        self.passes = params.passes if len(self.items) > 1 else 1
        self.reach = params.adhesion_range * model.spacing
        self.max_jump = params.max_jump
        self.speed, self.turn_rate = params.command_speed, params.command_turn_rate
        count = len(self.items)
        self.pose = np.array([np.concatenate(c.start) for c in self.items])  # (C, 7): position, quaternion
        self.commands = [None] * count      # ('pose', p, q) or ('twist', linear, angular), kept until replaced
        self.moving = np.zeros((count, 13))  # this step: start pose (7), linear and angular velocity (6)
        self.rates = np.zeros((count, 2))    # this step: |linear|, |angular|
        self.turned = np.zeros((count, 3, 3))  # this step: the rotation at its start
        self.total = np.zeros((count, 8))    # this step: impulse, moment, deepest, touched (contact.add_wrench)
        self.left = np.zeros(count)          # this step: deepest left inside after a substep
        self.inside = np.zeros(count)        # the last measure of the deepest particle inside
        self.travel = {}                     # this substep: collider name -> how far it and a particle may part
        n = model.count
        self.impulse = np.zeros((n, 3))
        self.depth = np.zeros(n)
        self.every = np.arange(n)            # all particles, for the speed bound
        self.near = np.zeros(n, np.int64)    # this substep: near[:count], the particles a contact can reach
        self.count = 0
        self.gathering = (np.zeros((count, 3)), np.zeros((count, 3)), np.array([c.radius for c in self.items]),
                       np.zeros(count), np.array([c.kind == PLANE for c in self.items]))  # contact.gather's

    @staticmethod
    def check(params, source):
        names = [item.name for item in params.shapes]
        if not names:
            raise SceneError(f'{source}: effects.colliders.shapes: give at least one collider, or drop the effect')
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise SceneError(f'{source}: effects.colliders.shapes: names must be unique; {", ".join(twice)} is '
                             'used twice')
        for k, item in enumerate(params.shapes):
            if not NAME.fullmatch(item.name):
                raise SceneError(f'{source}: effects.colliders.shapes[{k}].name: {item.name!r}: topics are named '
                                 'after it, so use letters, digits and underscores, starting with a letter')
            _check_shape(item, k, _mesh_base(source), source)

    def kept(self):
        return [Kept('pose', self.pose, None)]

    def carry(self, old):
        """Also the commands in force and the last measure of the depths (the poses are the State's)."""
        super().carry(old)
        self.commands = list(old.commands)
        self.inside[...] = old.inside

    def depths_inside(self, points):
        """Collider name -> how far the deepest of `points` (M x 3) is inside it at its pose now (0: none is)."""
        x = np.ascontiguousarray(points, dtype=np.float32)
        every = np.arange(len(x))
        out = {}
        for k, c in enumerate(self.items):
            rot = rotation_matrix(self.pose[k, 3:])
            out[c.name] = float(contact.depth_inside(x, every, len(x), c.kind, c.dims, c.grid, c.origin, c.inv_cell,
                                                     self.pose[k, :3], rot, c.radius))
        return out

    # -- commands from outside --------------------------------------------------------------------
    def names(self):
        return list(self.index)

    def describe(self):
        return [c.describe() for c in self.items]

    def _commanded(self, name):
        if name not in self.index:
            raise ColliderError(f'no collider {name!r}; the scene has {", ".join(self.index)}')
        k = self.index[name]
        if self.items[k].path is not None:
            raise ColliderError(f'collider {name!r} follows its path from the scene; it takes no commands')
        return k

    def command_pose(self, name, position, orientation):
        """Move collider `name` to this pose from the next step on (in one step, or at command_speed and
        command_turn_rate if it is further); ColliderError (nothing changed) if the pose is
        not finite, not a rotation, or further than max_jump from where the collider is."""
        k = self._commanded(name)
        p = np.asarray(position, dtype=np.float64)
        if p.shape != (3,) or not np.isfinite(p).all():
            raise ColliderError(f'collider {name!r}: position {tuple(np.ravel(p))} is not three finite numbers')
        try:
            q = motion.unit_quaternion(orientation)
        except ValueError as exc:
            raise ColliderError(f'collider {name!r}: {exc}') from None
        jump = float(np.linalg.norm(p - self.pose[k, :3]))
        if jump > self.max_jump:
            raise ColliderError(f'collider {name!r}: the pose is {jump:.3f} m from where it is, over max_jump = '
                                f'{self.max_jump:g} m in one step; send poses nearer each other (or raise '
                                'effects.colliders.max_jump)')
        self.commands[k] = ('pose', p, q)

    def command_twist(self, name, linear, angular):
        """Move collider `name` at this twist (world frame, m/s and rad/s) from the next step on, until another
        pose or twist; ColliderError (nothing changed) if it is not finite, would jump over max_jump a step or turn
        faster than command_turn_rate."""
        k = self._commanded(name)
        lin, ang = np.asarray(linear, dtype=np.float64), np.asarray(angular, dtype=np.float64)
        if lin.shape != (3,) or ang.shape != (3,) or not (np.isfinite(lin).all() and np.isfinite(ang).all()):
            raise ColliderError(f'collider {name!r}: the twist is not six finite numbers')
        if np.linalg.norm(lin) * self.dt > self.max_jump:
            raise ColliderError(f'collider {name!r}: {np.linalg.norm(lin):.3g} m/s moves it over max_jump = '
                                f'{self.max_jump:g} m in one step of {self.dt:g} s')
        if np.linalg.norm(ang) > self.turn_rate:
            raise ColliderError(f'collider {name!r}: it would turn at {np.linalg.norm(ang):.3g} rad/s, over '
                                f'command_turn_rate = {self.turn_rate:g} rad/s (or raise '
                                'effects.colliders.command_turn_rate)')
        self.commands[k] = ('twist', lin, ang)

    # -- stepping ---------------------------------------------------------------------------------
    def _next_pose(self, k, t_end):
        c, p, q = self.items[k], self.pose[k, :3], self.pose[k, 3:]
        if c.path is not None:
            return motion.on_path(*c.path, t_end)
        command = self.commands[k]
        if command is None:
            return p.copy(), q.copy()
        if command[0] == 'pose':
            return self._toward(k, p, q, command[1], command[2])
        return motion.advanced(p, q, command[1], command[2], self.dt)

    def _toward(self, k, p, q, target, turned):
        """A step toward a commanded pose at no more than command_speed and command_turn_rate (once there, it
        holds the pose)."""
        distance = float(np.linalg.norm(target - p))
        angle = float(np.linalg.norm(motion.rotation_vector(motion.multiply(turned, motion.conjugate(q)))))
        share = min(1.0, self.speed * self.dt / distance if distance > 0.0 else 1.0,
                    self.turn_rate * self.dt / angle if angle > 0.0 else 1.0)
        if share == 1.0:  # there: the command stays (a step taken again after a rollback must find it)
            return target.copy(), turned.copy()
        return p + share * (target - p), motion.slerp(q, turned, share)

    def _begin(self, state):
        """The step's motion of every collider: from its pose now to its next one at a constant velocity."""
        t_end = (state.step + 1) * self.dt
        for k in range(len(self.items)):
            p1, q1 = self._next_pose(k, t_end)
            jump = np.linalg.norm(p1 - self.pose[k, :3])
            if self.items[k].path is not None and jump > self.max_jump:  # a path's jump: put there, not swept
                self.moving[k] = np.concatenate([p1, q1, np.zeros(6)])
                continue
            linear, angular = motion.velocities(self.pose[k, :3], self.pose[k, 3:], p1, q1, self.dt)
            self.moving[k] = np.concatenate([self.pose[k], linear, angular])
        self.rates[:, 0] = np.linalg.norm(self.moving[:, 7:10], axis=1)
        self.rates[:, 1] = np.linalg.norm(self.moving[:, 10:13], axis=1)
        for k in range(len(self.items)):
            self.turned[k] = rotation_matrix(self.moving[k, 3:7])
        self.total[:] = 0.0
        self.left[:] = 0.0
        self.inside[:] = 0.0

    def _pose_at(self, k, s):
        """Pose of collider k a share s of the way through the step: (position, quaternion)."""
        m = self.moving[k]
        return m[:3] + s * self.dt * m[7:10], motion.multiply(motion.from_rotation_vector(s * self.dt * m[10:13]),
                                                               m[3:7])

    def _placed(self, k, s):
        """(position, rotation matrix) of collider k a share s of the way through the step; the matrix of the
        step's start when it does not turn (most colliders: no rotation per substep)."""
        m = self.moving[k]
        centre = m[:3] + s * self.dt * m[7:10]
        return centre, self.turned[k] if self.rates[k, 1] == 0.0 else rotation_matrix(self._pose_at(k, s)[1])

    def _gather(self, state, substep, h):
        """The particles this substep's contact can reach: within the distance a collider and a particle can close
        in it (twice: the move is taken back and again in pieces) of each collider's bounding sphere or plane."""
        centres, normals, radii, margins, planes = self.gathering
        closing = 2.0 * h * contact.max_speed(state.v, self.every, self.every.shape[0])
        for k, c in enumerate(self.items):
            centre, rot = self._placed(k, substep.index / substep.count)
            centres[k], normals[k] = centre, rot[:, 2]
            speed, spin = self.rates[k]
            sweep = h * (speed + (spin * c.radius if c.kind != PLANE else 0.0))
            margins[k] = math.inf if c.kind == PLANE and spin > 0.0 else 2.0 * sweep + closing + self.reach
        self.count = contact.gather(state.x, centres, normals, radii, margins, planes, self.near)

    def _moves(self, state, h):
        """Pieces a substep's move is taken in: in each, no collider and no particle near one moves further than
        half the thinnest collider's half thickness or half a spacing, whichever is less, so none crosses
        another."""
        particles, step = h * contact.max_speed(state.v, self.near, self.count), 0.5 * self.spacing
        travel = particles
        for c, (speed, spin) in zip(self.items, self.rates):
            self.travel[c.name] = h * (speed + (spin * c.radius if c.kind != PLANE else 0.0))
            travel = max(travel, self.travel[c.name])
            step = min(step, 0.5 * c.half_thickness)
        moves = max(1, min(MAX_MOVES, math.ceil(travel / step)))
        for name in self.travel:  # how far a particle and a collider may part in one move
            self.travel[name] = (self.travel[name] + particles) / moves
        return moves

    def _touch(self, state, k, s, h):
        c, m = self.items[k], self.moving[k]
        centre, rot = self._placed(k, s)
        contact.touch(state.x, state.v, state.mass, self.near, self.count, c.kind, c.dims, c.grid, c.origin,
                      c.inv_cell, centre, rot, m[7:10], m[10:13], c.friction,
                      c.adhesion * self.spacing ** 2, self.reach if c.adhesion > 0.0 else 0.0,
                      self.travel[c.name] if c.adhesion > 0.0 and h > 0.0 else 0.0, c.radius, h, self.impulse,
                      self.depth)
        contact.add_wrench(state.x, self.near, self.count, self.impulse, self.depth, centre, self.total[k])

    def collide(self, state, substep):
        """The substep's move taken again in pieces (_moves) by the particles near a collider, every collider in
        contact after each; then more passes at the substep's end (several colliders)."""
        if substep.index == 0:
            self._begin(state)
        else:  # what the last substep left inside, after every pass
            np.maximum(self.left, self.inside, out=self.left)
        n, h = substep.count, substep.h
        self._gather(state, substep, h)
        moves = self._moves(state, h)
        if moves > 1:
            contact.advance(state.x, state.v, self.near, self.count, -h)
        for j in range(moves):
            if moves > 1:
                contact.advance(state.x, state.v, self.near, self.count, h / moves)
            for k in range(len(self.items)):
                self._touch(state, k, (substep.index + (j + 1) / moves) / n, h / moves)
        for _ in range(1, self.passes):
            self._settle_pass(state, substep)
        self._measure(state, substep)
        if substep.index == n - 1:
            for k in range(len(self.items)):
                p, q = self._pose_at(k, 1.0)
                self.pose[k] = np.concatenate([p, q])

    def settle(self, state, substep):
        self._settle_pass(state, substep)
        self._measure(state, substep)

    def _settle_pass(self, state, substep):
        for k in range(len(self.items)):
            self._touch(state, k, (substep.index + 1) / substep.count, 0.0)  # no adhesion: its pull is per time

    def _measure(self, state, substep):
        """The deepest particle each collider has inside at the substep's end (the last call's is kept)."""
        for k, c in enumerate(self.items):
            centre, rot = self._placed(k, (substep.index + 1) / substep.count)
            self.inside[k] = contact.depth_inside(state.x, self.near, self.count, c.kind, c.dims, c.grid, c.origin,
                                             c.inv_cell, centre, rot, c.radius)

    def report(self):
        """The step's ColliderReports: poses and velocities, and the wrench each took over the step."""
        reports = []
        for k, c in enumerate(self.items):
            m, total = self.moving[k], self.total[k]
            reports.append(ColliderReport(
                c.name, tuple(self.pose[k, :3]), tuple(self.pose[k, 3:]), tuple(m[7:10]), tuple(m[10:13]),
                tuple(-total[0:3] / self.dt), tuple(-total[3:6] / self.dt), int(total[7]),
                max(self.left[k], self.inside[k]), float(total[6])))
        return tuple(reports)
