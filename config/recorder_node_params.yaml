# recorder_node parameters for launch/fourbar_rig.launch.py (meaning: fourbar_rig/recording.py).
recorder_node:
  ros__parameters:
    output_dir: ''                # '' = ./fourbar_bag_YYYYmmdd_HHMMSS
    topic_prefix: /fourbar        # everything the sim node publishes, /clock aside
    compression: zstd
    qos_depth: 5000               # [messages] subscription history: > 1 s of samples at 2751.2 Hz
