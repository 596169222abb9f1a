"""The Fast DDS profile the sim node runs with: fewer middleware wake-ups per paced group.

Paced, the sim node sends a group of samples every 1.8 ms (:mod:`fourbar_rig.realtime.pacing`).
Each send to a reliable reader also restarts Fast DDS's NACK-suppression timer, whose default
duration (0 s) wakes the participant's event thread after every group to mark the samples
acknowledgeable, contending with the publishing thread for the writer's lock.  Measured here
(one publisher process, 2751.2 Hz on two JointState topics in groups of 4, one reader process,
2 cores): 16.6 % of a core with the default, 12.0 % with 20 ms.  The cost: a sample the
middleware lost is repaired up to 20 ms later (a reader's NACK that soon after the send is
ignored, then answered), inside the lateness a reliable reader sees anyway.

``config/fastdds_sim.xml`` is that profile (the default DataWriter profile: every writer of the
process).  Fast DDS reads it from ``FASTDDS_DEFAULT_PROFILES_FILE`` when the process creates its
participant, i.e. at ``rclpy.init``; :func:`profile_environment` says what to set, and leaves a
user's own profile file, or another RMW, alone.  ROS-free.
"""

__all__ = ['PROFILE_FILE', 'PROFILE_ENV', 'profile_path', 'profile_environment']

from collections.abc import Mapping

from fourbar_rig.config import config_dirs

PROFILE_FILE = 'fastdds_sim.xml'
PROFILE_ENV = 'FASTDDS_DEFAULT_PROFILES_FILE'
_FASTDDS_RMWS = ('', 'rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp')   # '' = the default RMW


def profile_path() -> str | None:
    """Path of the shipped profile (installed share dir first, else the source tree); None if
    it is not found."""
    for d in config_dirs():
        if (d / PROFILE_FILE).is_file():
            return str(d / PROFILE_FILE)
    return None


def profile_environment(environ: Mapping[str, str]) -> dict[str, str]:
    """Variables to add to ``environ`` before rclpy starts: the profile file, unless the RMW is
    not Fast DDS (``RMW_IMPLEMENTATION``) or ``FASTDDS_DEFAULT_PROFILES_FILE`` is already set
    (the user's profile wins); empty if there is nothing to add."""
    if environ.get(PROFILE_ENV) or environ.get('RMW_IMPLEMENTATION', '') not in _FASTDDS_RMWS:
        return {}
    path = profile_path()
    return {PROFILE_ENV: path} if path else {}
