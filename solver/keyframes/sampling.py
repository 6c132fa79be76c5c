"""A keyframe mesh turned into what the schedule keeps: the keyframe particles
(centred, in the mesh's frame, one per body particle), facts about the fill,
and the scaled mesh for display. Pure and picklable, so it can run in the
node's mesh worker process as well as in-process for a scene's keyframes."""
from dataclasses import dataclass

import numpy as np

from .keyframe import KeyframeError
from .mesh_files import load_mesh
from .mesh_fill import mesh_volume, sample_exact


@dataclass(frozen=True)
class Limits:
    """What a keyframe mesh may cost and how far its volume may be from the body's."""
    max_faces: int = 500_000
    min_volume_ratio: float = 0.01
    max_volume_ratio: float = 1000.0
    max_bytes: int = 1 << 31
    roots: tuple = None  # None: any directory (a scene's own keyframes)


@dataclass(frozen=True)
class Sampled:
    points: np.ndarray  # count x 3, centred on their centroid, in the mesh's frame
    info: dict          # spacing_used, spacing_ratio, mesh_volume, body_volume, volume_ratio, watertight,
                        # scale_used (the file's scale, fit_volume included), mesh_origin (the file's origin, scaled,
                        # relative to the particles' centroid): what puts the file itself on the particles
    outline: tuple      # (vertices float32 about the particles' centroid, faces uint32): the mesh to draw


def sample_keyframe(kf, count, spacing, limits, advance=None):
    """Load, scale, check and fill the keyframe's mesh; a KeyframeError says why it cannot be used.
    advance(1) after each lattice fill of the search (progress)."""
    mesh = load_mesh(kf.mesh, limits.max_faces, limits.max_bytes, limits.roots)
    mesh.apply_scale(kf.scale)
    scale = kf.scale
    body_volume = count * spacing ** 3
    if kf.fit_volume:
        volume = mesh.volume if mesh.is_watertight else None
        if not volume or volume <= 0:
            raise KeyframeError('fit_volume needs a watertight mesh with a volume')
        fit = (body_volume / volume) ** (1.0 / 3.0)
        mesh.apply_scale(fit)
        scale *= fit
    volume = mesh_volume(mesh, count)
    ratio = volume / body_volume
    if not limits.min_volume_ratio <= ratio <= limits.max_volume_ratio:
        raise KeyframeError(f'the mesh (scaled by {kf.scale:g}) has {ratio:.3g} times the body\'s volume '
                            f'({volume:.3g} m^3 against {body_volume:.3g} m^3), outside [{limits.min_volume_ratio:g}, '
                            f'{limits.max_volume_ratio:g}] (control.min_volume_ratio, control.max_volume_ratio): '
                            + ('a flat, collinear or tiny mesh has no inside to fill; ' if ratio < 1 else '')
                            + 'change its scale or use fit_volume')
    points, used = sample_exact(mesh, count, volume, advance)
    centre = points.mean(axis=0)
    points -= centre
    if not mesh.is_watertight:
        volume = count * used ** 3  # open: the fill's
    info = {'spacing_used': used, 'spacing_ratio': used / spacing, 'mesh_volume': volume,
            'body_volume': body_volume, 'volume_ratio': volume / body_volume,
            'watertight': bool(mesh.is_watertight), 'scale_used': scale,
            'mesh_origin': [float(c) for c in -centre]}
    outline = ((np.asarray(mesh.vertices) - centre).astype(np.float32), np.asarray(mesh.faces, np.uint32))
    return Sampled(points, info, outline)
