"""sim_node's entry point: `ros2 run slime_ros sim_node`, `python -m slime_ros.ros.sim_node`.

Kept free of heavy imports, so that SIGINT or SIGTERM at any moment (while
rclpy, numba and the solver import, while the kernels warm up, while running,
or again while shutting down) ends the node the same way: exit 0 with a
summary, or "stopped before the first step", never a traceback. The node
itself is slime_ros.ros.node."""
import _signal  # builtin, loaded with the interpreter: a handler from this first line, before `signal` imports


def _stopped_early(signum, frame):
    """A signal while this module itself imports (`import signal` builds its enums for milliseconds)."""
    print('sim_node: stopped before the first step', flush=True)
    raise SystemExit(0)


for _sig in (_signal.SIGINT, _signal.SIGTERM):
    _signal.signal(_sig, _stopped_early)

import signal  # noqa: E402
import sys  # noqa: E402


AGAIN = 0.002  # s: a Stop a finalizer swallowed is raised again this much later


class Signals:
    """SIGINT/SIGTERM: before the node spins they abort start-up (Stop); while it spins rclpy's own
    handler (which runs first) shuts the executor down; while it finishes they are ignored."""

    class Stop(BaseException):
        """A signal arrived before the node was spinning."""

    def __init__(self):
        self.state = 'starting'
        self.arrived = False  # a signal came: whatever an interrupted import or build raises, it means stop
        self.pending = False  # a Stop a finalizer swallowed, not raised again yet
        self._unraisable = sys.unraisablehook
        sys.unraisablehook = self._swallowed  # until the node spins
        self.install()

    def _swallowed(self, unraisable):
        """A Stop raised inside a finalizer or a C callback (numba's JIT runs many) cannot leave it: Python
        prints it as "Exception ignored" and goes on starting. Raise it again a moment later, from a timer's
        signal, where it stops the start-up (again, should it fall in another finalizer)."""
        if isinstance(unraisable.exc_value, self.Stop) and self.state == 'stopping':
            self.state, self.pending = 'starting', True
            signal.signal(signal.SIGALRM, self._handle)
            signal.setitimer(signal.ITIMER_REAL, AGAIN)
            return
        self._unraisable(unraisable)

    def install(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)

    def _handle(self, signum, frame):
        self.arrived = True
        if self.state == 'starting':
            self.state, self.pending = 'stopping', False
            raise self.Stop()
        if self.state == 'stopping':
            print('sim_node: already stopping; the recordings are being finished', file=sys.stderr, flush=True)

    def running(self):
        """The node spins from here; a stop still pending (start-up ended before it came again) stops it now."""
        if self.pending:
            self.state, self.pending = 'stopping', False
            raise self.Stop()
        self.state = 'running'
        sys.unraisablehook = self._unraisable

    def stopping(self):
        self.state = 'stopping'
        sys.unraisablehook = self._unraisable
        self.install()  # over rclpy's handler: a second signal must not interrupt the finishing


def usage():
    """What `sim_node --help` prints: how to pass parameters, and each one with its default."""
    from slime_ros.ros.node import parameters
    lines = ['usage: sim_node [--ros-args [-p NAME:=VALUE]... [--params-file FILE]]', '',
             'parameters (config/sim_node.yaml lists and comments them all):']
    lines += [f'  {name} (default {default!r}): {descriptor.description}' for name, default, descriptor in parameters()]
    return '\n'.join(lines)


def main(args=None):
    own = (sys.argv[1:] if args is None else list(args))
    own = own[:own.index('--ros-args')] if '--ros-args' in own else own  # what follows is ROS's
    if '-h' in own or '--help' in own:
        print(usage())
        return 0
    signals = Signals()
    try:
        from slime_ros.ros import allocator
        allocator.cap_arenas()  # before rclpy's and numba's threads start
        from slime_ros.ros.node import run
        return run(args, signals)
    except Exception:  # Stop raised inside an extension module's import arrives as its ImportError
        if not signals.arrived:
            raise
        print('sim_node: stopped before the first step', flush=True)
        return 0
    except Signals.Stop:
        print('sim_node: stopped before the first step', flush=True)
        return 0
    finally:  # ignored from here to the exit (Python's own finalization would restore the default: death)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)


if __name__ == '__main__':
    sys.exit(main())
