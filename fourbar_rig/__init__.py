"""fourbar_rig: a virtual test rig of the flexible four-bar linkage of Wang (1984).

The package root and every module beside it are ROS-free (numpy/scipy only) and can be used
from a notebook; ``fourbar_rig.nodes`` holds the thin rclpy nodes on top.
"""

__version__ = '0.1.0'
