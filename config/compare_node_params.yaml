# compare_node parameters for launch/fourbar_rig.launch.py (meaning: fourbar_rig/compare_params.py).
# The default preset has no instrumentation, so the measured channels are <prefix>/gauges
# (ideal gauges); with an instrumented preset use /fourbar/gauges_measured (same field names).
compare_node:
  ros__parameters:
    rig_config: steel_342rpm      # the launch argument overrides it
    reference: model              # model | ideal_topic
    gauges_topic: /fourbar/gauges
    coupler_field: position[coupler_strain]
    rocker_field: position[rocker_strain]
    trigger_topic: /fourbar/trigger
