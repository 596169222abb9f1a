# +-45 deg graphite-epoxy four-bar, short links, at 280 RPM: the viscoelastic rig of Wang (1984), Ch. 5 and Fig. 5-4.
# SI units throughout; each number's source in the comment beside it.
name: composite_280rpm
description: >-
  Viscoelastic +-45 deg graphite-epoxy coupler and rocker (short links) with aluminum bearing
  housings, crank at 280 RPM, thesis mesh.  Material constants chosen from what the text states
  (see the material block and fourbar_rig/material.py); replace them by fits of real tests.
source: "Wang 1984 Ch. 5 (lengths, RPM), Ch. 4-1 (moduli, test stress and times); listing ISCO (section)"
linkage:
  ground: 0.3048        # 12 in
  crank: 0.05715        # 2.25 in (text; ISCO and Ch. 4 give 2.5 in)
  coupler: 0.2286       # 9 in, pin to pin
  rocker: 0.2286        # 9 in, pin to pin
  branch: open
  crank_inertia: 0.0    # kg m^2; the crank turns at constant speed, so it only matters in a speed transient
speed:
  rpm: 280              # Figs. 5-4 (280), 5-5..5-10 (205, 255, 297)
materials:
  laminate:             # generalized Maxwell (Prony) law; derivation in fourbar_rig/material.py
    kind: prony
    E_inf: 9.515e+09    # 1.38e6 psi (Ch. 5's modulus), read as the relaxed modulus
    terms:
      - {E: 1.2155e+10, tau: 1.212}   # SLS branch: E0 = 3.143e6 psi (tangent of the 0.5 s ramp),
                                      # tau from the 0.5 s ramp's secant 2.834e6 psi
      - {E: 2.275e+09, tau: 0.001487} # tau = 0.951 / w1, w1 = 2 pi 101.8 Hz (first bending mode): zeta ~ 0.025 there
                                      # (the laminate "damps much more than steel", Ch. 4-1)
    density: 1660.8     # 0.06 lbf/in^3 / standard gravity
  aluminum:
    kind: elastic
    E: 7.1016e+10       # 10.3e6 psi
    density: 2768.0     # 0.1 lbf/in^3 / standard gravity
links:
  coupler:              # from the crank pin A to the coupler-rocker pin B
    segments:
      - {name: housing_crank, length: 0.0381, width: 0.01905, depth: 0.01905, material: aluminum, elements: 1}   # element 1: 1.5 in, 0.75 x 0.75 in
      - {name: span, length: auto, width: 0.034544, depth: 0.003429, material: laminate, elements: 4}   # 6 in free span, 1.36 x 0.135 in (listing ISCO)
      - {name: housing_rocker, length: 0.0381, width: 0.03175, depth: 0.01905, material: aluminum, elements: 1}  # element 6: 1.5 in, 1.25 x 0.75 in
    gauge: {segment: span, position: 0.5}    # strain gauge at midspan
  rocker:               # from the ground pivot O4 to the coupler-rocker pin B
    segments:
      - {name: housing_ground, length: 0.0381, width: 0.03175, depth: 0.01905, material: aluminum, elements: 1}  # element 7: 1.5 in, 1.25 x 0.75 in
      - {name: span, length: auto, width: 0.034544, depth: 0.003429, material: laminate, elements: 4}   # 5.75 in free span
      - {name: housing_coupler, length: 0.04445, width: 0.04445, depth: 0.006858, material: aluminum, elements: 1}  # element 12: 1.75 in, 1.75 x 0.27 in
    gauge: {segment: span, position: 0.5}
damping:
  kind: none                # the laminate's damping is its viscoelasticity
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
