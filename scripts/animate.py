"""Animate a run: the slime coloured by speed (its surface, shaded, when the log has ~/surface; else its
particles) and, while a keyframe is steered to, its target mesh, written with matplotlib's Pillow writer (a
GIF: the README's animation comes from here).

    .venv/bin/python scripts/animate.py runs/default/run.mcap docs/slime.gif
    .venv/bin/python scripts/animate.py runs/default-offline/trajectory.npz out.gif [--fps 12] [--size 480x360]

From an MCAP log (sim_node's or slime-sim's): every surface on ~/surface (one frame each), or without any
every cloud on the slime's topic with its speed field, and the target marker's mesh (when its file is here). From a slime-sim trajectory.npz: the saved positions, speed
from the change between saved steps, no target. Exit 2 names a file that cannot be read."""
import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def from_log(path):
    """[(time, positions, speed)] of the slime's clouds, or [(time, Surface-like (vertices, faces, RGBA per
    vertex))] of its surfaces when the log has them, and [(time, (vertices, faces) or None)] of the target
    marker in a log (None: released, or its file is not here)."""
    from slime_ros.logs import mcap_log
    clouds, surfaces, targets = [], [], []
    for what, t, value in mcap_log.drawn(path):
        if what == 'cloud':
            clouds.append((t, *value[:2]))
        elif what == 'surface':
            surfaces.append((t, value))
        elif what == 'target':
            targets.append((t, None if value.action == value.DELETE else mcap_log.marker_mesh(value)))
    return (surfaces or clouds), targets


def from_trajectory(path):
    """[(time, positions, speed)] of a slime-sim trajectory.npz (speed: the change since the saved step before)."""
    data = np.load(path)
    steps, positions, dt = data['steps'], data['positions'], float(data['dt'])
    frames = []
    for k, (step, x) in enumerate(zip(steps, positions)):
        speed = np.zeros(len(x), np.float32) if k == 0 else \
            np.linalg.norm(x - positions[k - 1], axis=1) / ((step - steps[k - 1]) * dt)
        frames.append((step * dt, x, speed))
    return frames, []


def target_at(targets, t):
    """The target mesh in force at time t (the last marker up to t), or None."""
    mesh = None
    for when, posed in targets:
        if when <= t + 1e-9:
            mesh = posed
    return mesh


LIGHT = np.array([-0.4, -0.6, 0.7]) / np.linalg.norm([-0.4, -0.6, 0.7])  # from the viewer's upper left


def shaded(vertices, faces, colours):
    """Face colours of a surface lit from LIGHT: each face's vertex colour (a plain blue for a surface logged
    without colours), times ambient plus diffuse light."""
    if colours is None:
        colours = np.tile([0.16, 0.35, 0.86, 1.0], (len(vertices), 1))
    corners = vertices[faces]
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals /= np.maximum(np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
    light = 0.35 + 0.65 * np.clip(normals @ LIGHT, 0.0, 1.0)
    rgb = colours[faces][:, :, :3].mean(axis=1) * light[:, None]
    return np.hstack([np.clip(rgb, 0.0, 1.0), np.ones((len(faces), 1))])


def animate(frames, targets, out, fps=12, size=(480, 360), speed_scale=None):
    """Write the animation to `out` (frames: clouds (t, positions, speed) or surfaces (t, (vertices, faces,
    colours))); returns (frames written, speed drawn red in m/s, or None for surfaces: coloured as logged)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    surfaces = len(frames[0]) == 2
    every = np.concatenate([value[0] for _, value in frames] if surfaces else [x for _, x, _ in frames])
    top = None if surfaces else \
        speed_scale or float(np.percentile(np.concatenate([s for _, _, s in frames]), 99)) or 1.0
    dpi = 80
    fig = plt.figure(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
    ax = fig.add_subplot(projection='3d', computed_zorder=False)
    low, high = every.min(axis=0), every.max(axis=0)
    middle, half = 0.5 * (low + high), 0.5 * float((high - low).max())
    ax.set(xlim=(middle[0] - half, middle[0] + half), ylim=(middle[1] - half, middle[1] + half),
           zlim=(max(low[2], middle[2] - half), max(low[2], middle[2] - half) + 2 * half * 0.6))
    ax.set_box_aspect((1, 1, 0.6))
    ax.view_init(elev=28, azim=-60)
    ax.set_axis_off()
    fig.subplots_adjust(0, 0, 1, 1)
    label = fig.text(0.03, 0.93, '', fontsize=10, family='monospace')
    if surfaces:
        fig.text(0.03, 0.04, 'surface, colour: speed, blue at rest to red at 1 m/s', fontsize=8, color='0.35')
        dots = None
    else:
        t0, x0, s0 = frames[0]
        dots = ax.scatter(*x0.T, c=s0, cmap='turbo', vmin=0.0, vmax=top, s=2, linewidths=0, depthshade=False)
        fig.text(0.03, 0.04, f'colour: speed, 0 to {top:.2f} m/s', fontsize=8, color='0.35')
    shown = {'mesh': None, 'patch': None, 'surface': None}

    def draw(k):
        if surfaces:
            t, (vertices, faces, colours) = frames[k]
            if shown['surface'] is not None:
                shown['surface'].remove()
            shown['surface'] = ax.add_collection3d(Poly3DCollection(
                vertices[faces], facecolors=shaded(vertices, faces, colours), edgecolor='none', zorder=1))
        else:
            t, x, speed = frames[k]
            dots._offsets3d = (x[:, 0], x[:, 1], x[:, 2])
            dots.set_array(np.asarray(speed))
        label.set_text(f't = {t:.3f} s')
        mesh = target_at(targets, t)
        if mesh is not shown['mesh']:
            if shown['patch'] is not None:
                shown['patch'].remove()
            shown['mesh'], shown['patch'] = mesh, None
            if mesh is not None:
                vertices, faces = mesh
                shown['patch'] = ax.add_collection3d(Poly3DCollection(
                    vertices[faces], facecolor=(0.47, 0.78, 0.47, 0.12), edgecolor=(0.3, 0.6, 0.3, 0.35),
                    linewidths=0.4, zorder=-1))
        return label,

    movie = FuncAnimation(fig, draw, frames=len(frames), blit=False)
    movie.save(out, writer=PillowWriter(fps=fps))
    plt.close(fig)
    return len(frames), top


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('source', help='run.mcap (a slime_ros log) or trajectory.npz (slime-sim)')
    p.add_argument('out', help='animation file, e.g. docs/slime.gif')
    p.add_argument('--fps', type=float, default=12.0, help='frames per second of the animation (default 12)')
    p.add_argument('--size', default='480x360', help='width x height in pixels (default 480x360)')
    p.add_argument('--speed-scale', type=float, help='speed drawn red, m/s (default: the run\'s 99th percentile)')
    args = p.parse_args(argv)
    try:
        size = tuple(int(v) for v in args.size.lower().split('x'))
        if len(size) != 2 or min(size) < 16:
            raise ValueError
    except ValueError:
        p.error(f'--size {args.size!r}: give width x height in pixels, e.g. 480x360')
    if args.fps <= 0:
        p.error('--fps must be positive')
    try:
        if args.source.endswith('.npz'):
            frames, targets = from_trajectory(args.source)
        elif args.source.endswith('.mcap'):
            frames, targets = from_log(args.source)
        else:
            p.error(f'{args.source}: give a .mcap log or a .npz trajectory')
    except (OSError, ValueError, KeyError) as exc:
        print(f'animate: cannot read {args.source}: {exc}', file=sys.stderr)
        return 2
    if not frames:
        print(f'animate: {args.source} holds no slime cloud to animate', file=sys.stderr)
        return 2
    count, top = animate(frames, targets, args.out, args.fps, size, args.speed_scale)
    drawn = 'surfaces' if top is None else f'clouds, speed 0 to {top:.2f} m/s'
    print(f'animate: {count} frames ({drawn}), {os.path.getsize(args.out) / 1e6:.2f} MB: {args.out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
