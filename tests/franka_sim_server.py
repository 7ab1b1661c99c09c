"""franka-sim's server on 127.0.0.1 only, for the driver tests: run by the Python of the server's own
virtualenv (tests/test_franka_driver.py makes it; franka-sim pins numpy and mujoco versions of its own).
The FR3 model comes from FR3_MJCF (the project's specs/robots/fr3.xml: nothing is downloaded).
SIGTERM stops it. The robot's motion limits and communication constraints are enforced, as on the
real robot (franka-sim only logs them by default)."""
import signal
import sys
import threading

from franka_sim import FrankaSimServer

server = FrankaSimServer(host="127.0.0.1", port=1337, enable_vis=False, enable_gripper=False,
                         enforce_comm_constraints=True, enforce_motion_limits=True)


def _stop(signum, frame):
    threading.Thread(target=server.stop, daemon=True).start()      # start() returns once stopped


signal.signal(signal.SIGTERM, _stop)
signal.signal(signal.SIGINT, _stop)
try:
    server.start()              # blocks: the 1 kHz physics loop runs in this thread
finally:
    server.stop()
sys.exit(0)
