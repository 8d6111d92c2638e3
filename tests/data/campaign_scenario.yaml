# The campaign tests' scenario: the default one with a 0.5 s settle time (3 s runs).
# Times are scenario seconds (0 = start of the run); angles in rad.
name: campaign-tests
duration_s: 20.0
flight_time_start_s: 60.0     # flight time at the start of the run, s
rate_hz: 500.0                # graph / simulation rate, Hz
seed: 7
settle_s: 0.5                 # short runs of the campaign tests (3 s)
program:                      # commanded attitude (perturbation from the nominal trajectory)
  t_s: [0.0, 2.0, 6.0, 20.0]
  pitch_rad: [0.0, 0.0, 0.03, 0.03]
  yaw_rad: [0.0, 0.0, 0.0, 0.0]
wind:
  gusts:
    - {plane: pitch, start_s: 8.0, duration_s: 1.5, amplitude_rad: 0.01}
    - {plane: yaw, start_s: 12.0, duration_s: 1.0, amplitude_rad: -0.008}
  turbulence_rad: 0.002       # RMS wind angle of first-order turbulence
  turbulence_tau_s: 0.5
modal_excitation: [0.02, 0.02, 0.02]   # RMS buffet force per mode, m/s^2 (white, per tick)
sensor:
  rate_noise_rad_s: 2.0e-4
  angle_noise_rad: 2.0e-5
  rate_bias_rad_s: 0.0
  quantization_rad_s: 0.0
  latency_samples: 0
