# sim_node parameters for launch/fourbar_rig.launch.py (units and meaning: fourbar_rig/sim_params.py).
sim_node:
  ros__parameters:
    rig_config: steel_342rpm      # preset name or YAML path (the launch argument overrides it)
    rpm: 0.0                      # [rpm] motor set-point; 0 = the preset's; settable at runtime
    motor_accel_rpm_s: 100.0      # [rpm/s] ramp of a set-point change
    sample_rate_hz: 2751.2        # [Hz] acquisition rate (Wang 1984: 0.000363467 s a datum)
    real_time_factor: 1.0         # simulated s per wall s; 0 = as fast as possible
    joint_state_rate_hz: 100.0    # [Hz] (rounded to sample_rate_hz / integer)
    duration_s: 0.0               # [s] simulated; 0 = until stopped
    publish_clock: false          # /clock for use_sim_time consumers
    topic_prefix: /fourbar
    block_period_s: 0.05          # [s] timer period, one block of samples a tick
    start: steady                 # steady | rest
    publish_ideal: true           # <prefix>/ideal, one more message a sample
    wait_for_subscribers: 1       # the recorder on every per-sample topic before streaming
