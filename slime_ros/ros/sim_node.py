"""sim_node's entry point: `ros2 run slime_ros sim_node`, `python -m slime_ros.ros.sim_node`.

Kept free of heavy imports, so that SIGINT or SIGTERM at any moment (while
rclpy, numba and the solver import, while the kernels warm up, while running,
or again while shutting down) ends the node the same way: exit 0 with a
summary, or "stopped before the first step", never a traceback. The node
itself is slime_ros.ros.node."""
import signal
import sys


class Signals:
    """SIGINT/SIGTERM: before the node spins they abort start-up (Stop); while it spins rclpy's own
    handler (which runs first) shuts the executor down; while it finishes they are ignored."""

    class Stop(BaseException):
        """A signal arrived before the node was spinning."""

    def __init__(self):
        self.state = 'starting'
        self.arrived = False  # a signal came: whatever an interrupted import or build raises, it means stop
        self.install()

    def install(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._handle)

    def _handle(self, signum, frame):
        self.arrived = True
        if self.state == 'starting':
            self.state = 'stopping'
            raise self.Stop()
        if self.state == 'stopping':
            print('sim_node: already stopping; the recordings are being finished', file=sys.stderr, flush=True)

    def running(self):
        self.state = 'running'

    def stopping(self):
        self.state = 'stopping'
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
