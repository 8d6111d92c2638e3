# Default vehicle of flv_ros: a two-stage-class flexible launch vehicle, first-stage
# flight from lift-off to burnout.  Sized after the public references of DESIGN.md §2
# (Greensite's NASA CR-832 vehicle: first bending mode 16.5 rad/s at lift-off rising to
# ~32 rad/s at burnout, zeta 0.005, |sigma_INS| 0.125 -> 0.203 rad/m, TVC servo 70 rad/s,
# zeta 0.7, 20 ms delay; a three-mode multistage vehicle: 16.0, 46.5, 93.9 rad/s).
#
# Units: SI, radians.  Body x forward, pitch about y, yaw about z.  Every entry of
# `rigid` may be a scalar (constant over the flight) or a list with one value per
# `flight_time_s` point; the plant interpolates linearly in flight time.
#
# Sign conventions of Eq. (1) as written in the seed:
#   Cz_alpha, Cy_beta  normal/side-force slopes (negative: the force opposes alpha/beta)
#   x_ac               aerodynamic centre position relative to the CG, positive AFT (m);
#                      negative = AC ahead of the CG = aerodynamically unstable
#   d_x                gimbal position relative to the CG, positive AFT (m)
#   C_T                thrust-vector coefficient of one actuated engine (N/rad)
# Modal data per plane and mode: omega (rad/s), zeta (-), sigma = mode-shape slope at the
# INS (rad/m), f = mode deflection at the gimbal (m/m), K = control force per unit
# generalized mass (m/s^2 per rad of deflection per unit f).
name: flv-ref-2stage
description: >
  Reference first stage, 300 t at lift-off, 150 s burn, aerodynamically unstable
  through max-q (t ~ 60-90 s), three bending modes per plane.
flight_time_s: [0.0, 20.0, 40.0, 60.0, 72.0, 90.0, 110.0, 130.0, 150.0]
rigid:
  rho: [1.225, 0.95, 0.60, 0.30, 0.235, 0.10, 0.045, 0.015, 0.004]    # kg/m^3
  U0: [15.0, 150.0, 300.0, 430.0, 520.0, 700.0, 1000.0, 1400.0, 1900.0]  # m/s
  S: 10.2          # reference area, m^2
  D: 3.6           # reference length (diameter), m
  T: [4.0e6, 4.1e6, 4.2e6, 4.35e6, 4.4e6, 4.5e6, 4.55e6, 4.6e6, 4.6e6]   # thrust, N
  m: [300000.0, 272000.0, 244000.0, 216000.0, 199000.0, 174000.0, 146000.0, 118000.0, 90000.0]
  Iy: [2.2e7, 2.0e7, 1.8e7, 1.6e7, 1.45e7, 1.28e7, 1.08e7, 0.88e7, 0.68e7]  # kg m^2
  Iz: [2.2e7, 2.0e7, 1.8e7, 1.6e7, 1.45e7, 1.28e7, 1.08e7, 0.88e7, 0.68e7]  # kg m^2
  Cz_alpha: -4.0   # 1/rad
  Cx0: 0.35
  Cz_q: -2.0
  Cm_q: -40.0
  Cy_beta: -4.0    # 1/rad
  Cy_r: 2.0
  Cn_r: -40.0
  x_ac: [-13.0, -13.5, -14.0, -14.5, -15.0, -15.0, -14.5, -14.0, -13.5]   # m, + aft
  C_T: [1.0e6, 1.02e6, 1.05e6, 1.09e6, 1.1e6, 1.12e6, 1.14e6, 1.15e6, 1.15e6]  # N/rad
  d_x: [18.0, 18.2, 18.5, 18.8, 19.0, 19.3, 19.6, 20.0, 20.3]             # m, + aft
# Sources of the modal numbers (issue 13):
#   mode 1: omega 16.5 -> 31.8 rad/s (18.9 at 72 s), zeta 0.005, sigma 0.125 -> 0.203 rad/m:
#     Greensite's NASA CR-832 benchmark vehicle (DESIGN.md §2).
#   modes 2, 3: omega from the published three-mode vehicle (16.0 / 46.5 / 93.9 rad/s)
#     shifted to this vehicle (44 / 88 rad/s at lift-off) and rising with the burn
#     (assumed).  zeta 0.008 / 0.010: assumed (higher modes slightly better damped).
#   sigma_2, sigma_3 (0.30 -> 0.38, 0.45 -> 0.53 rad/m): ASSUMED, no public source.  For
#     comparison, a uniform free-free beam normalised to unit deflection at the gimbal has
#     end-station slopes in the ratio beta_2 L / beta_1 L = 7.853 / 4.730 = 1.66 and
#     10.996 / 4.730 = 2.32 to mode 1; the file's ratios (2.4, 3.6 at lift-off) are larger,
#     i.e. an INS station nearer an antinode of the slope of modes 2-3 than of mode 1.
#   K_j (6, 9, 16; f_j = 1): ASSUMED.  K_j f_j = (control force per rad) phi_j(gimbal) / M_j
#     with M_j the generalized mass; a uniform free-free beam (M_j = m / 4) would give
#     8 C_T / m = 27 -> 102 m/s^2 per rad over the flight, i.e. 2-17x more.  The values are
#     chosen so that mode 1 of the rigid autopilot alone carries +12 to +17 dB of loop gain
#     at resonance (unstable without vibration control: the case the bench studies) and
#     modes 2-3 are marginal; the benchmark vehicle (vehicle_benchmark.yaml) keeps them.
modes:
  pitch:
    - omega: [16.5, 17.2, 17.9, 18.5, 18.9, 20.5, 23.5, 27.5, 31.8]
      zeta: 0.005
      sigma: [-0.125, -0.134, -0.144, -0.154, -0.160, -0.170, -0.182, -0.193, -0.203]
      f: 1.0
      K: 6.0
    - omega: [44.0, 45.0, 46.0, 46.8, 47.5, 49.0, 51.5, 54.0, 57.0]
      zeta: 0.008
      sigma: [0.30, 0.31, 0.32, 0.33, 0.34, 0.35, 0.36, 0.37, 0.38]
      f: 1.0
      K: 9.0
    - omega: [88.0, 90.0, 92.0, 93.5, 94.5, 97.0, 100.0, 104.0, 108.0]
      zeta: 0.010
      sigma: [0.45, 0.46, 0.47, 0.48, 0.49, 0.50, 0.51, 0.52, 0.53]
      f: 1.0
      K: 16.0
  yaw:
    - omega: [16.6, 17.3, 18.0, 18.6, 19.0, 20.6, 23.6, 27.6, 31.9]
      zeta: 0.005
      sigma: [-0.125, -0.134, -0.144, -0.154, -0.160, -0.170, -0.182, -0.193, -0.203]
      f: 1.0
      K: 6.0
    - omega: [44.2, 45.2, 46.2, 47.0, 47.7, 49.2, 51.7, 54.2, 57.2]
      zeta: 0.008
      sigma: [0.30, 0.31, 0.32, 0.33, 0.34, 0.35, 0.36, 0.37, 0.38]
      f: 1.0
      K: 9.0
    - omega: [88.3, 90.3, 92.3, 93.8, 94.8, 97.3, 100.3, 104.3, 108.3]
      zeta: 0.010
      sigma: [0.45, 0.46, 0.47, 0.48, 0.49, 0.50, 0.51, 0.52, 0.53]
      f: 1.0
      K: 16.0
servo:
  omega_n: 70.0               # rad/s
  zeta: 0.7
  max_deflection_rad: 0.0873  # 5 deg
  max_rate_rad_s: 0.5236      # 30 deg/s
  delay_s: 0.02               # transport delay, s
autopilot:
  crossover_rad_s: 2.5        # design gain crossover of the rigid loop
  phase_margin_deg: 40.0      # design phase margin at that crossover
