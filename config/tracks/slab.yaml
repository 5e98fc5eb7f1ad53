# Slab tram track (seed 001 sites 10-14, "concrete slab track"), per rail. Typical values,
# each with its reasoning; the seeds give none.
name: slab
description: Concrete slab tram track with resilient rail fastenings
rail:
  profile: Ri60N grooved tram rail (assumed)
  bending_stiffness_n_m2: 6.4e+6   # as ballasted.yaml
  mass_kg_m: 60.0
support:
  # Discrete fastenings every 0.65 m (typical of direct-fixation slab track).
  spacing_m: 0.65
  # Resilient fastening pad, 40 MN/m, 20 kN s/m (softer than ballasted-track pads, as
  # usual for slab track to give a similar track stiffness).
  pad_stiffness_n_m: 4.0e+7
  pad_damping_n_s_m: 2.0e+4
  # The slab under one fastening and one rail: 0.65 m x 1.25 m (half width) x 0.30 m x
  # 2400 kg/m^3 = 585 kg.
  sleeper_mass_kg: 585.0
  # Base layer under the slab (hydraulically bound base on subgrade), 1 GN/m per
  # fastening, 200 kN s/m (stiff; assumed).
  ballast_stiffness_n_m: 1.0e+9
  ballast_damping_n_s_m: 2.0e+5
foundation:
  # Subgrade under the slab as a coupled lumped mass: Lysmer's analog for the 0.65 m x
  # 1.25 m footprint (equivalent radius 0.51 m) on soil G = 50 MPa, rho = 1900 kg/m^3,
  # nu = 0.33: k = 4 G r / (1 - nu) = 152 MN/m, c = 3.4 r^2 sqrt(G rho) / (1 - nu) = 0.41 MN s/m,
  # participating mass 0.27 rho r^3 / (1 - nu) ~ 100 kg; strong coupling to the
  # neighbours (the slab is continuous): 200 MN/m, 100 kN s/m.
  mass_kg: 100.0
  stiffness_n_m: 1.52e+8
  damping_n_s_m: 4.1e+5
  coupling_stiffness_n_m: 2.0e+8
  coupling_damping_n_s_m: 1.0e+5
elements_per_bay: 2
margin_m: 8.0  # as ballasted.yaml
# Absorbing ends inside the margin (a sponge layer, see railvib/physics/track.py): over
# the last 3 m, viscous damping c = eta(x) m rising quadratically to 2e4 1/s, which
# attenuates a 1 kHz bending wave (group velocity ~2.9 km/s) by ~7 nepers on its way
# to the end and back (2 x 2e4 / 3 x 3 m / (2 x 2900 m/s)); tested against a long fixed
# track.
absorbing_ends:
  length_m: 3.0
  max_damping_rate_1_s: 2.0e+4
