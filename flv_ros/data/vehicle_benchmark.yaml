# Benchmark vehicle of flv_ros (issue 13): the public Greensite / Saturn-V-class benchmark
# numbers where they exist, the default vehicle's where none is published.
# Sources:
#   [G]  A. L. Greensite, "Analysis and Design of Space Vehicle Flight Control Systems",
#        NASA CR-820..832 (1967-70), vehicle data as used in public course material
#        (DESIGN.md §2): M_alpha up to ~3.4 s^-2, M_delta 3.2 -> 10.8 s^-2, first bending
#        mode 16.5 rad/s at lift-off, 18.9 at max-q (72 s), 31.8 at 150 s, zeta 0.005,
#        sigma at the INS 0.125 -> 0.203 rad/m, TVC servo 70 rad/s / zeta 0.7 / 20 ms delay.
#   [M]  the published three-mode multistage vehicle of DESIGN.md §2: 16.0, 46.5, 93.9 rad/s.
#   [D]  flv_ros/data/vehicle_default.yaml (assumed numbers of the default vehicle).
# Units, sign conventions and the meaning of every key: see vehicle_default.yaml.
# The rigid numbers are chosen so that the derived coefficients of Eq. (1) hit [G]:
#   M_alpha = rho U0^2 S x_ac Cz_alpha / (2 Iy)  -> 3.40 s^-2 at 72 s (max-q), the shape
#             of the default trajectory's dynamic pressure elsewhere;
#   M_delta = |b_q| = 2 C_T d_x / Iy             -> 3.2 s^-2 at lift-off, 10.8 at 150 s,
#             linear in flight time in between (assumed: [G] gives the end points).
name: flv-benchmark-greensite
description: >
  Greensite/Saturn-V-class benchmark first stage: M_alpha up to 3.4 s^-2, M_delta
  3.2-10.8 s^-2, bending 16.5 -> 31.8 rad/s (mode 1), 46.5 / 93.9 rad/s (modes 2, 3).
flight_time_s: [0.0, 20.0, 40.0, 60.0, 72.0, 90.0, 110.0, 130.0, 150.0]
rigid:
  # trajectory (rho, U0): [D], max-q 31.8 kPa at 72 s as in [G] (max-q at 72 s)
  rho: [1.225, 0.95, 0.60, 0.30, 0.235, 0.10, 0.045, 0.015, 0.004]    # kg/m^3 [D]
  U0: [15.0, 150.0, 300.0, 430.0, 520.0, 700.0, 1000.0, 1400.0, 1900.0]  # m/s [D]
  S: 10.2          # m^2 [D]
  D: 3.6           # m [D]
  T: [4.0e6, 4.1e6, 4.2e6, 4.35e6, 4.4e6, 4.5e6, 4.55e6, 4.6e6, 4.6e6]   # N [D]
  m: [300000.0, 272000.0, 244000.0, 216000.0, 199000.0, 174000.0, 146000.0, 118000.0, 90000.0]  # kg [D]
  Iy: [2.2e7, 2.0e7, 1.8e7, 1.6e7, 1.45e7, 1.28e7, 1.08e7, 0.88e7, 0.68e7]  # kg m^2 [D]
  Iz: [2.2e7, 2.0e7, 1.8e7, 1.6e7, 1.45e7, 1.28e7, 1.08e7, 0.88e7, 0.68e7]  # kg m^2 [D]
  Cz_alpha: -6.0   # 1/rad, assumed (slender body with flare; sets M_alpha with x_ac)
  Cx0: 0.35        # [D]
  Cz_q: -2.0       # [D]
  Cm_q: -40.0      # [D]
  Cy_beta: -6.0    # 1/rad, = Cz_alpha (axisymmetric)
  Cy_r: 2.0        # [D]
  Cn_r: -40.0      # [D]
  # x_ac: [D]'s profile x 1.690, so that M_alpha(72 s) = 3.40 s^-2 [G] with Cz_alpha -6
  x_ac: [-21.97, -22.82, -23.66, -24.51, -25.35, -25.35, -24.51, -23.66, -22.82]  # m, + aft
  # C_T = M_delta Iy / (2 d_x), M_delta 3.2 -> 10.8 s^-2 [G] (linear in time, assumed)
  C_T: [1.956e6, 2.315e6, 2.543e6, 2.655e6, 2.613e6, 2.573e6, 2.417e6, 2.153e6, 1.809e6]  # N/rad
  d_x: [18.0, 18.2, 18.5, 18.8, 19.0, 19.3, 19.6, 20.0, 20.3]             # m, + aft [D]
modes:
  pitch:
    # mode 1: omega 16.5 / 18.9 (72 s) / 31.8 (150 s), zeta 0.005, sigma 0.125 -> 0.203 [G];
    # intermediate points as [D] (smooth rise with the propellant burn, assumed)
    - omega: [16.5, 17.2, 17.9, 18.5, 18.9, 20.5, 23.5, 27.5, 31.8]
      zeta: 0.005
      sigma: [-0.125, -0.134, -0.144, -0.154, -0.160, -0.170, -0.182, -0.193, -0.203]
      f: 1.0       # [D] (normalised at the gimbal)
      K: 6.0       # [D]: no published generalized mass; assumed as the default vehicle
    # modes 2, 3: 46.5 / 93.9 rad/s at lift-off [M]; rising as sqrt of mode 1's ratio
    # (assumed: higher modes stiffen less with the burn); zeta, sigma, K as [D] (assumed,
    # no published numbers)
    - omega: [46.5, 47.5, 48.4, 49.2, 49.8, 51.8, 55.5, 60.0, 64.6]
      zeta: 0.008
      sigma: [0.30, 0.31, 0.32, 0.33, 0.34, 0.35, 0.36, 0.37, 0.38]
      f: 1.0
      K: 9.0
    - omega: [93.9, 95.9, 97.8, 99.4, 100.5, 104.7, 112.1, 121.2, 130.4]
      zeta: 0.010
      sigma: [0.45, 0.46, 0.47, 0.48, 0.49, 0.50, 0.51, 0.52, 0.53]
      f: 1.0
      K: 16.0
  yaw:
    # the yaw plane: the pitch modes 0.1 rad/s higher (assumed, as [D]: near-axisymmetric)
    - omega: [16.6, 17.3, 18.0, 18.6, 19.0, 20.6, 23.6, 27.6, 31.9]
      zeta: 0.005
      sigma: [-0.125, -0.134, -0.144, -0.154, -0.160, -0.170, -0.182, -0.193, -0.203]
      f: 1.0
      K: 6.0
    - omega: [46.6, 47.6, 48.5, 49.3, 49.9, 51.9, 55.6, 60.1, 64.7]
      zeta: 0.008
      sigma: [0.30, 0.31, 0.32, 0.33, 0.34, 0.35, 0.36, 0.37, 0.38]
      f: 1.0
      K: 9.0
    - omega: [94.0, 96.0, 97.9, 99.5, 100.6, 104.8, 112.2, 121.3, 130.5]
      zeta: 0.010
      sigma: [0.45, 0.46, 0.47, 0.48, 0.49, 0.50, 0.51, 0.52, 0.53]
      f: 1.0
      K: 16.0
servo:
  omega_n: 70.0               # rad/s [G]
  zeta: 0.7                   # [G]
  max_deflection_rad: 0.0873  # 5 deg [D]
  max_rate_rad_s: 0.5236      # 30 deg/s [D]
  delay_s: 0.02               # s [G]
autopilot:
  # assumed design point: with M_alpha 3.4 s^-2 (unstable root 1.84 rad/s) the default
  # 2.5 rad/s leaves 5.6 dB low-side gain margin at max-q; 3.0 rad/s gives 7.5 dB
  crossover_rad_s: 3.0
  phase_margin_deg: 40.0      # [D]
