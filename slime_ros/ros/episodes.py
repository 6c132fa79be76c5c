"""sim_node's episode services, what a learning loop or a test harness drives a simulator with (Gazebo's
/reset_simulation and /pause_physics): `~/reset` (std_srvs/Trigger) back to the scene's first state,
`~/pause` (std_srvs/SetBool) to hold or resume the run, `~/step` (std_srvs/Trigger) one output step while
paused. Standard types only: no custom interface can be built here.

A reset is Simulation.reset(), a copy of the state kept before the first step: the kernels, meshes,
publishers, subscriptions and recordings stay as they are, the parameters in force are applied again,
and a run after it is bit-identical to a fresh start (one thread). The recordings go on: the episode's
times are recorded after the last one's (RunLog.new_episode), and a `reset` status marks the place."""
import time

from std_srvs.srv import SetBool, Trigger


class Episodes:
    """The services of one SimNode, and the count of its episodes; `node.paused` holds the run."""

    def __init__(self, node):
        self.node = node
        self.number = 1
        self.steps_before, self.seconds_before = 0, 0.0  # of the episodes before this one
        self.recorded_at = 0.0  # the recording's time of this episode's t = 0
        node.create_service(Trigger, '~/reset', self.reset)
        node.create_service(SetBool, '~/pause', self.pause)
        node.create_service(Trigger, '~/step', self.step)

    @property
    def steps(self):
        """Output steps over every episode so far."""
        return self.steps_before + self.node.outputs.step

    @property
    def seconds(self):
        """Simulated seconds over every episode so far."""
        return self.seconds_before + self.node.outputs.time

    def reset(self, request, response):
        """Back to step 0 of the scene: keyframes and mesh bodies still loading are dropped (rejected, with the
        reason), the keyframes sent and bodies spawned in the episode are gone with it, the colliders are where
        the scene puts them; paused stays paused."""
        node = self.node
        began = time.perf_counter()
        dropped = sorted(node.loading)
        for kf_id in dropped:
            node._drop_loading(kf_id, 'dropped by ~/reset before its mesh was loaded: the episode it was sent '
                                      'for is over; send it again')
        pairing = node.sim.pairing_in_worker()
        if pairing is not None:
            node.worker.cancel(pairing[2])
        node._end_wait()
        steps, seconds = node.outputs.step, node.outputs.time
        node.sim.reset()
        node.spawner.reset()
        node._apply(node._check(node._given()))  # every parameter in force, as at start-up; real_time_factor's
        # anchors the clock again (held if paused)
        self.steps_before += steps
        self.seconds_before += seconds
        self.recorded_at += seconds + node.sim.dt  # one step's time between the episodes in the recording
        self.number += 1
        node.outputs.step, node.outputs.time = 0, 0.0
        node.log.new_episode(self.number, self.steps_before, self.recorded_at)
        took = time.perf_counter() - began
        node.status('reset', episode=self.number, previous_steps=steps, previous_seconds=seconds,
                    recorded_at=self.recorded_at, keyframes_dropped=dropped, paused=node.paused, seconds=took)
        response.success = True
        response.message = (f'episode {self.number}: back to step 0 of {node.sim.scene.source} after {steps} steps '
                            f'({seconds:.4g} s) of episode {self.number - 1}, in {1000 * took:.1f} ms'
                            + ('; paused: ~/step steps it, ~/pause false resumes it' if node.paused else ''))
        return response

    def pause(self, request, response):
        """data true holds the run (no step, /clock held, topics quiet but ~/status and /diagnostics); false
        resumes it at the real-time factor asked, from now (no catch-up burst for the time it was held)."""
        node = self.node
        response.success = True
        if request.data == node.paused:
            response.message = f"already {'paused' if node.paused else 'running'}; nothing changed"
            return response
        node.paused = request.data
        if node.paused:
            node._end_wait()
            node.timer.cancel()
        else:
            node._schedule_timer()
        event = 'paused' if node.paused else 'resumed'
        node.status(event, episode=self.number)
        response.message = f'{event} at step {node.outputs.step} ({node.outputs.time:.6g} s) of episode {self.number}'
        return response

    def step(self, request, response):
        """One output step while paused, answered once its outputs are published (and recorded); a keyframe
        whose mesh is due and still in the worker is waited for as a running step would wait."""
        node = self.node
        if not node.paused:
            response.success = False
            response.message = ('the simulation is running; ~/step takes one step while it is paused: call '
                                '~/pause with data: true first (nothing changed)')
            return response
        began = time.perf_counter()
        if node.started is None:
            node.started = began
        while node._waiting_for_meshes():
            node._collect_meshes()
        stepping = time.perf_counter()
        node._step()
        done = time.perf_counter()
        waited = f', after {stepping - began:.2f} s waiting for a mesh' if stepping - began > 0.01 else ''
        response.success = True
        response.message = (f'step {node.outputs.step} at {node.outputs.time:.6g} s of episode {self.number} '
                            f'(step {self.steps} of the run) in {1000 * (done - stepping):.1f} ms{waited}')
        return response
