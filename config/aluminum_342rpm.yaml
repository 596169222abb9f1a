# Aluminum coupler and rocker (long-link geometry of the text) at 342 RPM, sections, density and damping from the 1984 listing.
# SI units throughout; each number's source in the comment beside it.
name: aluminum_342rpm
description: >-
  Aluminum coupler and rocker (long-link geometry of the text) at 342 RPM, sections, density and damping from the 1984 listing.
source: "rig-data.md (listing values); geometry Wang 1984 Ch. 5 (the listing falls through into short links: not copied)"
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
  aluminum_link:
    kind: elastic
    E: 7.1016e+10       # 10.3e6 psi (listing)
    density: 2768.0     # 0.1 lbf/in^3 / standard gravity
  aluminum:
    kind: elastic
    E: 7.1016e+10       # 10.3e6 psi
    density: 2768.0     # 0.1 lbf/in^3 / standard gravity
links:
  coupler:              # from the crank pin A to the coupler-rocker pin B
    segments:
      - {name: housing_crank, length: 0.0381, width: 0.01905, depth: 0.01905, material: aluminum, elements: 1}   # element 1: 1.5 in, 0.75 x 0.75 in
      - {name: span, length: auto, width: 0.014732, depth: 0.0020193, material: aluminum_link, elements: 4}   # 9 in free span, 0.58 x 0.0795 in (listing)
      - {name: housing_rocker, length: 0.0381, width: 0.03175, depth: 0.01905, material: aluminum, elements: 1}  # element 6: 1.5 in, 1.25 x 0.75 in
    gauge: {segment: span, position: 0.5}    # strain gauge at midspan
  rocker:               # from the ground pivot O4 to the coupler-rocker pin B
    segments:
      - {name: housing_ground, length: 0.0381, width: 0.03175, depth: 0.01905, material: aluminum, elements: 1}  # element 7: 1.5 in, 1.25 x 0.75 in
      - {name: span, length: auto, width: 0.014732, depth: 0.0020193, material: aluminum_link, elements: 4}   # 8.75 in free span, 0.58 x 0.0795 in (listing)
      - {name: housing_coupler, length: 0.04445, width: 0.04445, depth: 0.006858, material: aluminum, elements: 1}  # element 12: 1.75 in, 1.75 x 0.27 in
    gauge: {segment: span, position: 0.5}
damping:
  kind: mass_proportional   # C = 2 zeta (2 pi f) M; the listing uses 2 zeta f (no 2 pi)
  zeta: 0.0048               # listing
  frequency_hz: 60.0         # listing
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
