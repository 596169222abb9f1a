# The steel rig at 342 RPM with its instrumentation chain switched on: gauges, bridge, noise,
# filter, 12-bit acquisition, trigger jitter, drive ripple, calibration error, pivot misalignment.
# SI units throughout; each number's source in the comment beside it.
name: steel_realistic
description: >-
  steel_342rpm with the signal chain between the beam and the bag turned on (Wang 1984,
  Ch. 4-3 and 6); values and their reasons in fourbar_rig/instrumentation.py.
source: Wang 1984, Ch. 5 (link lengths, RPM, section, E); rig-data.md (housings, density, damping)
linkage:
  ground: 0.4064        # 16 in (text; the listing's 16.12 in is not used)
  crank: 0.05715        # 2.25 in
  coupler: 0.3048       # 12 in, pin to pin
  rocker: 0.3048        # 12 in, pin to pin
  branch: open
  crank_inertia: 0.0    # kg m^2; the crank turns at constant speed, so it only matters in a speed transient
speed:
  rpm: 342              # text (ELASTO hard-codes 340)
materials:
  steel:
    kind: elastic
    E: 2.0684e+11       # 30e6 psi
    density: 8303.9     # 0.3 lbf/in^3 / standard gravity (the listing divides by 384 in/s^2)
  aluminum:
    kind: elastic
    E: 7.1016e+10       # 10.3e6 psi
    density: 2768.0     # 0.1 lbf/in^3 / standard gravity
links:
  coupler:              # from the crank pin A to the coupler-rocker pin B
    segments:
      - {name: housing_crank, length: 0.0381, width: 0.01905, depth: 0.01905, material: aluminum, elements: 1}   # element 1: 1.5 in, 0.75 x 0.75 in
      - {name: span, length: auto, width: 0.01905, depth: 0.001397, material: steel, elements: 4}                 # 9 in free span, 0.75 x 0.055 in (text)
      - {name: housing_rocker, length: 0.0381, width: 0.03175, depth: 0.01905, material: aluminum, elements: 1}  # element 6: 1.5 in, 1.25 x 0.75 in
    gauge: {segment: span, position: 0.5}    # strain gauge at midspan
  rocker:               # from the ground pivot O4 to the coupler-rocker pin B
    segments:
      - {name: housing_ground, length: 0.0381, width: 0.03175, depth: 0.01905, material: aluminum, elements: 1}  # element 7: 1.5 in, 1.25 x 0.75 in
      - {name: span, length: auto, width: 0.01905, depth: 0.001397, material: steel, elements: 4}                 # 8.75 in free span
      - {name: housing_coupler, length: 0.04445, width: 0.04445, depth: 0.006858, material: aluminum, elements: 1}  # element 12: 1.75 in, 1.75 x 0.27 in
    gauge: {segment: span, position: 0.5}
damping:
  kind: mass_proportional   # C = 2 zeta (2 pi f) M; the listing uses 2 zeta f (no 2 pi)
  zeta: 0.01                # listing, steel
  frequency_hz: 31.1        # listing, steel
model:
  coupling: full            # rotating-frame terms of eq. 3-1.8 included; 'thesis' drops them
  axial_force: quasistatic  # geometric stiffness from the rigid-body inertia loads
  gravity: [0.0, 0.0]       # neglected, as the thesis (assumption 4)
integration:
  scheme: generalized_alpha # Chung-Hulbert; the thesis used Newmark average acceleration
  rho_inf: 0.9              # average acceleration (rho_inf = 1) lets the unresolved high modes grow
                            # ~2 %/rev under the time-varying pin matrices (Floquet multiplier 1.02):
                            # fine for the thesis' one revolution, not for a rig that runs for hours
  step_deg: 1.0             # one step per degree of crank rotation, as the thesis
  revolutions: 3
instrumentation:
  gauge:
    gauge_factor: 2.0          # metal-foil gauges, nominal 2.0 (the factor the chain inverts)
    bridge: quarter            # one active gauge a link: shows the quarter-bridge non-linearity
    excitation_V: 5.0          # usual bridge excitation of a strain-gauge conditioner
    amplifier_gain: 1000.0     # ~1e-4 bending strain -> ~0.25 V at the ADC
    amplifier_offset_V: 0.01   # residual zero of a manually balanced bridge
    position_offset_m: 0.002   # gauge bonded ~2 mm off the midspan by hand
    angle_deg: 2.0             # gauge axis 2 deg off the link axis
    poisson_ratio: 0.29        # steel link (only used with angle_deg)
  noise:
    white_rms_V: 0.01          # thesis: shielded cables still picked up noise
    hum_hz: 60                 # thesis rig in the USA (Michigan State): 60 Hz mains
    hum_amplitude_V: 0.03      # thesis: EM noise "a major signal conditioning problem"
    hum_harmonics: [0.1, 0.3]  # 120 Hz and 180 Hz; odd harmonics dominate transformer hum
    spike_rate_hz: 0.5         # thesis: "unknown sources of electromagnetic noise"
    spike_amplitude_V: 0.2
    seed: 1984
  filter:
    order: 2                   # thesis: a home-built low pass of variable cut-off
    cutoff_hz: 100.0           # above the steel links' modes (~31 Hz), below 2751/2 Hz
  adc:
    sample_period_s: 0.000363467  # thesis: the PDP-11/03 "one datum in 0.000363467 s"
    range_V: 10.0              # +-10 V input range, typical lab A/D module
    bits: 12                   # 12-bit converter, typical of the PDP-11 lab I/O modules
  trigger:
    latency_s: 0.0002          # Schmitt trigger + start at the next sample clock (~0.5 T_s)
    jitter_s: 0.0001           # ~T_s/sqrt(12): the start is quantised to the sample clock
    miss_probability: 0.01     # the thesis names "choosing the start of a revolution"
  drive:
    setpoint_error_rpm: 0.5    # speed set by eye on the counter via the motor controller
    ripple_fraction: 0.005     # 4 in flywheel against the linkage's inertia torque
    ripple_phase_deg: 0.0
    drift_rpm_per_s: 0.01      # D-C motor warming up over a run
  rig:
    calibration_gain_error: 0.05   # thesis: calibration "the most critical" error source
    pivot_misalignment_m: [0.0005, -0.0003]  # thesis: rocker ground pivot re-aligned by hand
