"""exact_ros.node_main: the exit code of a node process when its shutdown races a callback, and when it is a bug.

rclpy shuts the context down from a thread of its own on SIGINT/SIGTERM; a callback running at that moment may
raise (a publish on the invalid context, an error chained to the KeyboardInterrupt). CI once saw ``act_policy``
exit 1 at the end of the bringup test this way. Each case runs a real node process and sends it a real signal;
the race is made certain by a callback that signals its own process and then raises.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent('''
    import os, signal, sys, time
    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import String
    from exact_ros import node_main
    from exact_ros.node_main import run_node

    MODE, SIG = sys.argv[1], getattr(signal, sys.argv[2])

    class Racer(Node):
        def __init__(self):
            super().__init__('racer')
            self.pub = self.create_publisher(String, 'racer_out', 10)
            self.create_timer(0.05, self.tick)
            print('started', flush=True)

        def tick(self):
            if MODE == 'bug':
                raise RuntimeError('a bug in a callback')
            deadline = time.monotonic() + 5.0
            try:  # until the signal was handled (noted) and rclpy's thread has shut the context down
                os.kill(os.getpid(), SIG)
                while not (node_main.SIGNALS and not rclpy.ok()) and time.monotonic() < deadline:
                    time.sleep(0.001)
                self.fail_after_shutdown()
            except KeyboardInterrupt as ki:  # SIGINT: as code that turns it into an error of its own (chained)
                while rclpy.ok() and time.monotonic() < deadline:
                    time.sleep(0.001)
                try:
                    self.fail_after_shutdown()
                except Exception as exc:
                    raise exc from ki

        def fail_after_shutdown(self):
            if MODE == 'publish':
                self.pub.publish(String(data='after shutdown'))  # on the invalid context: RCLError
            raise RuntimeError('raised while shutting down')

    def closing_fails(node):
        raise OSError('the bag could not be finalised')

    sys.exit(run_node(Racer, 'racer', on_exit=closing_fails if MODE == 'on_exit' else None))
''')


def run_script(script: str, *argv: str) -> subprocess.CompletedProcess:
    """``script`` (dedented) in a fresh interpreter, DDS on this machine only."""
    env = {**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    return subprocess.run([sys.executable, '-c', textwrap.dedent(script), *argv], capture_output=True, text=True,
                          timeout=60, env=env)


def run(mode: str, sig: str = 'SIGINT') -> subprocess.CompletedProcess:
    return run_script(SCRIPT, mode, sig)


def run_failing_factory(error: str, after: str = 'sys.exit(rc)') -> subprocess.CompletedProcess:
    """``run_node`` on a factory that raises ``error`` (Python source), then ``after`` with its exit code ``rc``."""
    return run_script(f'''
import os, signal, sys, time
from exact_ros.node_main import run_node

def factory():
    raise {error}

rc = run_node(factory, 'failing')
{after}
''')


@pytest.mark.parametrize('sig', ['SIGINT', 'SIGTERM'])
@pytest.mark.parametrize('mode', ['raise', 'publish', 'on_exit'])
def test_an_error_raised_while_a_signal_shuts_the_node_down_is_a_clean_exit(mode, sig):
    r = run(mode, sig)
    assert r.returncode == 0, r.stdout + r.stderr
    assert 'started' in r.stdout
    if mode == 'on_exit':
        assert 'on_exit during shutdown: OSError: the bag could not be finalised' in r.stderr, r.stderr
    else:
        assert 'shutdown raced a callback' in r.stderr, r.stderr


def test_an_error_in_a_callback_with_no_shutdown_is_a_failure_with_its_traceback():
    r = run('bug')
    assert r.returncode == 1, r.stdout + r.stderr
    assert 'RuntimeError: a bug in a callback' in r.stderr


@pytest.mark.parametrize('sig', ['SIGINT', 'SIGTERM'])
def test_a_signal_while_the_node_is_built_exits_cleanly(sig):
    """A signal while the factory runs (a policy loading): 0, not a traceback out of the half-built node."""
    script = textwrap.dedent('''
        import os, signal, sys, time
        import rclpy
        from rclpy.node import Node
        from exact_ros.node_main import run_node

        def factory():
            os.kill(os.getpid(), getattr(signal, sys.argv[1]))
            deadline = time.monotonic() + 5.0
            while rclpy.ok() and time.monotonic() < deadline:
                time.sleep(0.001)
            return Node('late')  # on the shut-down context: raises

        sys.exit(run_node(factory, 'early'))
    ''')
    r = run_script(script, sig)
    assert r.returncode == 0, r.stdout + r.stderr


def test_a_bad_parameter_at_start_is_still_exit_1():
    r = run_failing_factory("ValueError('parameter checkpoint: give the policy checkpoint file')")
    assert r.returncode == 1
    assert 'start failed: parameter checkpoint: give the policy checkpoint file' in r.stderr


def test_sigint_raises_only_while_a_node_is_built(monkeypatch):
    """rclpy calls the Python handler when it likes (CI saw it run while a failed start was being handled)."""
    import signal as _signal

    from exact_ros import node_main
    monkeypatch.setattr(node_main, 'SIGNALS', [])
    node_main._note(_signal.SIGINT, None)  # outside build: noted, nothing raised
    assert node_main.SIGNALS == [_signal.SIGINT]

    def loading():
        node_main._note(_signal.SIGINT, None)  # as if the signal landed while the policy loads
        raise AssertionError('not interrupted')

    node, exc = node_main.build(loading)
    assert node is None and isinstance(exc, KeyboardInterrupt)
    assert node_main.stopped_while_starting(exc)
    node_main._note(_signal.SIGINT, None)  # after build: noted again, still nothing raised
    assert node_main.SIGNALS == [_signal.SIGINT] * 3
    assert node_main.build(lambda: 'built') == ('built', None)
    bad, err = node_main.build(lambda: int('x'))
    assert bad is None and isinstance(err, ValueError)


def test_a_sigint_after_a_failed_start_keeps_the_exit_code():
    """The signal arriving late, after run_node returned 1: the process still exits 1, not with a traceback."""
    r = run_failing_factory("ValueError('parameter checkpoint: give the policy checkpoint file')",
                            "os.kill(os.getpid(), signal.SIGINT)\ntime.sleep(0.5)\nprint('still here', flush=True)\n"
                            "sys.exit(rc)")
    assert r.returncode == 1, r.stdout + r.stderr
    assert 'still here' in r.stdout and 'KeyboardInterrupt' not in r.stderr, r.stderr


def test_a_bug_in_the_factory_is_raised_with_its_traceback():
    """Not one of the startup errors and no signal: a bug, raised (exit 1 by Python), not logged as bad input."""
    r = run_failing_factory("RuntimeError('a bug while building')")
    assert r.returncode == 1, r.stdout + r.stderr
    assert 'Traceback' in r.stderr and 'RuntimeError: a bug while building' in r.stderr, r.stderr
    assert 'start failed' not in r.stderr and 'stopped while starting' not in r.stderr, r.stderr
