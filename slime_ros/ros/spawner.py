"""sim_node's ~/spawn: bodies (of the scene's material, or of one of its materials) added and removed at run time by
visualization_msgs/Marker (slime_ros.topics.spawn_messages says which markers), what an episode puts where
it needs slime. The callback only checks a marker and queues it (at most MAX_QUEUED); the node's 20 ms
timer does one a call, so a flood of markers never holds the step for long. A primitive is added then
(Simulation.add_body: a rebuild carrying the state over, about 10 ms at 10k); a MESH_RESOURCE is filled in
the mesh worker under the keyframe meshes' limits (roots, bytes, faces, CPU time and memory), then added. Every marker gets a verdict on ~/status: body_spawned,
body_removed or spawn_rejected with the reason (nothing changed), and is recorded like a keyframe marker."""
import time
from collections import deque
from dataclasses import replace

from rclpy.serialization import serialize_message
from visualization_msgs.msg import Marker

from slime_ros.topics.messages import check_size
from slime_ros.topics.outputs import LATCHED, type_name
from slime_ros.topics.spawn_messages import marker_to_spawn
from solver.footprint import available_bytes, human, parse_bytes
from solver.keyframes.keyframe import KeyframeError
from solver.scene import check_body
from solver.schema import SceneError
from solver.spawn import SpawnError

MAX_QUEUED = 32  # spawn markers checked and waiting to be done; more are refused


class Spawner:
    """The spawned bodies of one SimNode, by ns/id."""

    def __init__(self, node, qos):
        self.node = node
        self.names = [None] * len(node.sim.scene.bodies)  # body index -> the ns/id it was spawned as (None: the scene's)
        self.loading = {}  # ns/id -> (body block, worker job, wall time of its marker) while a mesh body is filled
        self.queue = deque()  # (action, name, body block or None, tag, wall time of its marker), checked, not yet done
        self.counts = {'spawned': 0, 'removed': 0, 'rejected': 0}
        self.topic = node.resolve_topic_name('~/spawn')
        node.create_subscription(Marker, '~/spawn', self.on_marker, qos)

    def spawned(self):
        return [n for n in self.names if n is not None]

    def body_index(self, name):
        """The index of the body a keyframe's `body:` word names: an index, or a spawned body's ns/id."""
        count = len(self.names)
        if name.isdigit() and int(name) < count:
            return int(name)
        if name in self.names:
            return self.names.index(name)
        known = ', '.join(repr(n) for n in self.spawned()) or 'none'
        raise KeyframeError(f'no body {name!r}: give an index from 0 to {count - 1} or the ns/id of a spawned body '
                            f'(spawned: {known})')

    def on_marker(self, marker):
        """Check a marker and queue what it asks for (collect() does it); never raises, never rebuilds the run
        here: a flood of markers costs the step one rebuild a collect at most."""
        n = self.node
        began = time.perf_counter()
        tag = f'{marker.ns[:64]}/{marker.id}'
        try:
            check_size(marker, 'spawn')  # before anything is copied: an over-long marker is not recorded either
            n.log.message(self.topic, type_name(marker), serialize_message(marker), n.outputs.time, LATCHED)
            action, name, data = marker_to_spawn(marker, n.get_parameter('frame_id').value, n.roots,
                                                 n.get_parameter('max_mesh_bytes').value)
            body = check_body(data, 'spawn', name, n.sim.scene) if action == 'add' else None
            if len(self.queue) >= MAX_QUEUED:
                raise SpawnError(f'spawn {tag!r}: {MAX_QUEUED} spawn markers are waiting to be done; wait for their '
                                 'verdicts on ~/status before sending more')
            self.queue.append((action, name, body, tag, began))
        except (SpawnError, KeyframeError, SceneError) as exc:
            self._reject(tag, str(exc))
        except Exception as exc:  # a bad message must never stop the simulation
            n.get_logger().error(f'spawn {tag} failed unexpectedly: {exc!r}')
            self._reject(tag, f'spawn {tag} could not be used: {exc!r}')

    def _do(self, action, name, body, began):
        if action == 'add':
            self._add(name, body, began)
        elif action == 'delete':
            self._remove([name])
        else:
            self._remove([s for s in self.spawned() + list(self.loading) if name is None or s.startswith(f'{name}/')])

    def _add(self, name, body, began):
        self._drop_loading(name, 'replaced by a newer marker with the same id before its mesh was filled')
        if body.shape == 'mesh':
            n = self.node
            limits = replace(n.sim.keyframe_limits(), max_bytes=n.get_parameter('max_mesh_bytes').value,
                             roots=tuple(n.roots))
            job = n.worker.fill(body.mesh, body.scale, n.sim.model.spacing, limits)
            self.loading[name] = (body, job, began)
            n.status('body_loading', id=name)
            return
        self._place(name, body, None, began)

    def _place(self, name, body, points, began):
        """Add the body (in place of the one of that name, if any); SpawnError says why not."""
        n = self.node
        if n.loading:
            raise SpawnError(f'spawn {name!r}: keyframes are loading ({", ".join(sorted(n.loading))}), each sampled '
                             "for its body's particles, found by index: wait for their verdicts, then spawn")
        if points is None:
            from solver.bodies import sample
            points = sample(body, n.sim.model.spacing, n.sim.scene.base_dir, 'spawn')
        self._check_memory(name, len(points))
        instead = self.names.index(name) if name in self.names else None
        index = n.sim.add_body(body, points, instead)
        if instead is not None:
            self.names.pop(instead)
        self.names.append(name)
        self.counts['spawned'] += 1
        n.status('body_spawned', id=name, body=index, shape=body.shape, particles=len(points),
                 replaced=instead is not None, total_particles=n.sim.model.count,
                 seconds=time.perf_counter() - began)

    def _check_memory(self, name, count):
        """SpawnError if the run with `count` more particles would be over max_memory, or its rebuild (which
        holds the run twice while it carries the state over) over the memory available now."""
        n = self.node
        fp = n.footprint
        particles = n.sim.model.count + count
        total = particles * fp.bytes_per_particle + sum(fp.fixed.values())
        text = n.get_parameter('max_memory').value
        if text and total > parse_bytes(text):
            raise SpawnError(f'spawn {name!r}: {particles:,} particles would need about {human(total)}, over '
                             f'max_memory = {text}; spawn a smaller body, remove one, or raise max_memory')
        need, available = particles * fp.bytes_per_particle, available_bytes()
        if available is not None and need > available:
            raise SpawnError(f'spawn {name!r}: the rebuild with {particles:,} particles needs about {human(need)} '
                             f'more, and this machine has {human(available)} available; spawn a smaller body')

    def _remove(self, names):
        n = self.node
        for name in names:
            if name in self.loading:
                self._drop_loading(name, 'removed (DELETE or DELETEALL) before its mesh was filled')
                continue
            if name not in self.names:
                known = ', '.join(self.spawned()) or 'none'
                raise SpawnError(f'spawn {name!r}: no spawned body has that ns/id (spawned: {known}); the '
                                 "scene's own bodies are not removed by marker")
            index = self.names.index(name)
            n.sim.remove_body(index)
            self.names.pop(index)
            self.counts['removed'] += 1
            n.status('body_removed', id=name, total_particles=n.sim.model.count)

    def _drop_loading(self, name, reason):
        if name in self.loading:
            _, job, _ = self.loading.pop(name)
            self.node.worker.cancel(job)
            self._reject(name, f'spawn {name!r}: {reason}')

    def _reject(self, tag, reason):
        self.counts['rejected'] += 1
        self.node.get_logger().warning(f'spawn rejected: {reason}', throttle_duration_sec=0.1)
        self.node.status('spawn_rejected', id=tag, reason=reason)

    def collect(self):
        """Do the oldest queued marker, and add the mesh bodies the worker has filled (reject the ones it could
        not, or that no longer fit); called every 20 ms by the node's timer."""
        if self.queue:
            action, name, body, tag, began = self.queue.popleft()
            try:
                self._do(action, name, body, began)
            except (SpawnError, KeyframeError, SceneError) as exc:
                self._reject(tag, str(exc))
            except Exception as exc:  # a body the solver could not take must never stop the simulation
                self.node.get_logger().error(f'spawn {tag} failed unexpectedly: {exc!r}')
                self._reject(tag, f'spawn {tag} could not be done: {exc!r}')
        for name, (body, job, began) in list(self.loading.items()):
            if not job.done():
                continue
            del self.loading[name]
            try:
                points = job.result() + body.center
                self._place(name, body, points, began)
            except (SpawnError, KeyframeError) as exc:
                self._reject(name, str(exc))

    def reset(self):
        """~/reset: the scene's bodies again; a marker not yet done and a mesh body still in the worker are dropped."""
        while self.queue:
            _, _, _, tag, _ = self.queue.popleft()
            self._reject(tag, f'spawn {tag!r}: dropped by ~/reset before it was done: the episode it was sent for '
                              'is over; send it again')
        for name in list(self.loading):
            self._drop_loading(name, 'dropped by ~/reset before its mesh was filled: the episode it was sent '
                                     'for is over; send it again')
        self.names = [None] * len(self.node.sim.scene.bodies)
