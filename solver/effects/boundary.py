"""Walls: an axis-aligned box container and half-space planes, with Coulomb
friction and restitution.

After integration each particle found behind a wall is put back on it; its
velocity into the wall is reversed and scaled by the restitution, and its
tangential speed is reduced by friction times the normal speed change
(Coulomb: the tangential impulse is at most mu times the normal one), never
past zero. Each particle is handled on its own, so the kernel is parallel.
For the sweeps integrator the same contact acts on velocities before the
move (`limit_velocity`): one that would carry a particle behind a wall
within the substep is cut so that the particle ends on it."""
import numpy as np
from numba import njit, prange

from .base import EffectBase
from ..schema import Field, SceneError, Section

PARAMS = Section('walls: a box container and/or planes', {
    'box': Section('particles stay inside this axis-aligned box', {
        'min': Field('vec3', 'lower corner, m'),
        'max': Field('vec3', 'upper corner, m'),
    }, optional=True),
    'planes': Field('list', 'half-spaces particles stay in front of', [], item=Section('a plane', {
        'point': Field('vec3', 'a point on the plane, m'),
        'normal': Field('vec3', 'normal pointing to the allowed side (normalised here)'),
    })),
    'friction': Field('float', 'Coulomb friction coefficient mu', 0.3, low=0.0, high=10.0, tested=(0.0, 2.0)),
    'restitution': Field('float', 'share of the normal speed kept after a hit (0: no bounce)', 0.0,
                         low=0.0, high=1.0, tested=(0.0, 1.0)),
})


def wall_planes(params, source='<scene>'):
    """(points, unit normals) of every wall, the box as six inward planes."""
    points, normals = [], []
    if params.box is not None:
        lo, hi = np.asarray(params.box.min), np.asarray(params.box.max)
        if np.any(hi <= lo):
            raise SceneError(f'{source}: effects.boundary.box: max {tuple(hi)} must exceed min {tuple(lo)} '
                             'on every axis')
        for k in range(3):
            n = np.zeros(3)
            n[k] = 1.0
            points += [lo, hi]
            normals += [n, -n]
    for k, plane in enumerate(params.planes):
        n = np.asarray(plane.normal)
        length = np.linalg.norm(n)
        if length == 0.0:
            raise SceneError(f'{source}: effects.boundary.planes[{k}].normal: must not be zero')
        points.append(np.asarray(plane.point))
        normals.append(n / length)
    if not points:
        raise SceneError(f'{source}: effects.boundary: give a box and/or planes, or drop the effect')
    return np.array(points, dtype=np.float64), np.array(normals, dtype=np.float64)


def _depths(points, walls):
    """How far each point (rows) lies behind each wall (columns), m; 0 in front."""
    origins, normals = walls
    return np.maximum(0.0, -np.einsum('ijk,jk->ij', points[:, None, :] - origins[None], normals))


def depth_behind(points, walls):
    """How far each point lies behind the walls ((points, unit normals) of wall_planes), m; 0 in front."""
    return _depths(points, walls).max(axis=1)


def shift_inside(points, walls, passes=16):
    """The translation that brings every point in front of the walls, moving each wall's deepest point onto
    it (one pass for a box; planes at angles need a few), or None when the points do not fit between them."""
    shift = np.zeros(3)
    for _ in range(passes):
        need = _depths(points + shift, walls).max(axis=0)
        if need.max() <= 1e-9 * max(1.0, np.abs(points).max()):
            return shift
        shift += need @ walls[1]
    return None


@njit(cache=True, parallel=True)
def _solve_walls(x, v, points, normals, friction, restitution):
    for i in prange(x.shape[0]):
        for k in range(points.shape[0]):
            n0, n1, n2 = normals[k, 0], normals[k, 1], normals[k, 2]
            depth = ((x[i, 0] - points[k, 0]) * n0 + (x[i, 1] - points[k, 1]) * n1
                     + (x[i, 2] - points[k, 2]) * n2)
            if depth >= 0.0:
                continue
            x[i, 0] -= depth * n0
            x[i, 1] -= depth * n1
            x[i, 2] -= depth * n2
            vn = v[i, 0] * n0 + v[i, 1] * n1 + v[i, 2] * n2
            if vn >= 0.0:
                continue
            t0 = v[i, 0] - vn * n0
            t1 = v[i, 1] - vn * n1
            t2 = v[i, 2] - vn * n2
            vt = np.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
            dvn = -(1.0 + restitution) * vn
            scale = 0.0
            if vt > friction * dvn:
                scale = 1.0 - friction * dvn / vt
            vn_after = -restitution * vn
            v[i, 0] = scale * t0 + vn_after * n0
            v[i, 1] = scale * t1 + vn_after * n1
            v[i, 2] = scale * t2 + vn_after * n2


@njit(cache=True, parallel=True)
def _limit_walls(x, v, points, normals, h, friction, restitution):
    """Speculative contact: a normal velocity that would carry a particle behind a wall within h becomes the
    one that ends it on the wall, plus the restitution's share of the excess turned back (at the wall: -e vn,
    as _solve_walls leaves it); the tangential speed drops by friction times that change, never past zero."""
    for i in prange(x.shape[0]):
        for k in range(points.shape[0]):
            n0, n1, n2 = normals[k, 0], normals[k, 1], normals[k, 2]
            depth = ((x[i, 0] - points[k, 0]) * n0 + (x[i, 1] - points[k, 1]) * n1
                     + (x[i, 2] - points[k, 2]) * n2)
            vn = v[i, 0] * n0 + v[i, 1] * n1 + v[i, 2] * n2
            least = -max(depth, 0.0) / h
            if vn >= least:
                continue
            after = least + restitution * (least - vn)
            change = after - vn
            t0 = v[i, 0] - vn * n0
            t1 = v[i, 1] - vn * n1
            t2 = v[i, 2] - vn * n2
            vt = np.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
            scale = 0.0
            if vt > friction * change:
                scale = 1.0 - friction * change / vt
            v[i, 0] = scale * t0 + after * n0
            v[i, 1] = scale * t1 + after * n1
            v[i, 2] = scale * t2 + after * n2


class Effect(EffectBase):
    stage = 'collision'
    step_us = 0.007  # bench/bench_footprint.py (footprint.py says how)

    def __init__(self, params, model, weight, dt):
        self.points, self.normals = wall_planes(params)
        self.friction = params.friction
        self.restitution = params.restitution
        self.box = None if params.box is None else (np.asarray(params.box.min, np.float64),
                                                    np.asarray(params.box.max, np.float64))

    @staticmethod
    def check(params, source):
        wall_planes(params, source)

    def bounds(self):
        return self.box

    def collide(self, state, substep):
        _solve_walls(state.x, state.v, self.points, self.normals, self.friction, self.restitution)

    settle = collide

    def limit_velocity(self, state, h, v):
        _limit_walls(state.x, v, self.points, self.normals, h, self.friction, self.restitution)
