rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    flv_ros.duration_s: '6.0'
    flv_ros.format: '1'
    flv_ros.git_commit: 4c0440b77cf486d812189e8d3e3df0d780c52105+dirty
    flv_ros.graph_diagnostics: '{"controller": {"commands": "3000", "degraded": "false",
      "degraded_ticks": "0", "fade": "1.0", "foreign_future": "0", "foreign_nonfinite":
      "0", "foreign_shape": "0", "foreign_stale": "0", "foreign_unverified": "0",
      "inputs_lost": "0", "inputs_matched": "false", "inputs_overflow": "0", "instance":
      "2415-11347370371019", "last_tick": "2999", "matched:/flv/controller/command":
      "1", "max_tick_ms": "6.919", "mean_tick_us": "1392.0", "needs_estimator": "true",
      "outputs_matched": "true", "overruns": "526", "rate_hz": "500.0", "ready": "false",
      "rejected_future": "0", "rejected_missing": "0", "rejected_nonfinite": "0",
      "rejected_shape": "0", "rejected_stale": "0", "timing": "lockstep", "vibration_control":
      "proposed", "watchdog_ticks": "0"}, "estimator": {"foreign_future": "0", "foreign_nonfinite":
      "0", "foreign_shape": "0", "foreign_stale": "0", "foreign_unverified": "0",
      "inputs_lost": "0", "inputs_matched": "false", "inputs_overflow": "0", "instance":
      "2417-11346482133486", "last_tick": "2999", "lock_acquired": "6", "lock_lost":
      "1", "locked_pitch": "2", "locked_yaw": "3", "matched:/flv/estimator/modes":
      "2", "max_tick_ms": "18.772", "mean_tick_us": "1513.5", "outputs_matched": "true",
      "overruns": "704", "rate_hz": "500.0", "ready": "false", "rejected_future":
      "0", "rejected_missing": "0", "rejected_nonfinite": "0", "rejected_shape": "0",
      "rejected_stale": "0", "ticks": "3000", "timing": "lockstep"}, "ins": {"dropouts":
      "0", "inputs_matched": "false", "instance": "2419-11346695437399", "matched:/flv/ins/angle":
      "2", "matched:/flv/ins/rate": "3", "matched:/flv/ins/tick": "3", "max_tick_ms":
      "14.502", "mean_tick_us": "1046.9", "outputs_matched": "true", "overruns": "343",
      "rate_hz": "500.0", "ready": "false", "rejected_future": "0", "rejected_nonfinite":
      "0", "rejected_shape": "0", "rejected_stale": "0", "samples": "3000", "ticks":
      "3000", "timing": "lockstep"}, "plant": {"command_clamps": "0", "commands":
      "3000", "foreign_markers": "0", "inputs_matched": "true", "instance": "2421-11344500238551",
      "late_commands": "0", "matched:/flv/plant/truth": "2", "n_ticks": "3000", "outputs_matched":
      "true", "overruns": "0", "rate_hz": "500.0", "ready": "true", "rejected_future":
      "0", "rejected_nonfinite": "0", "rejected_stale": "0", "rejected_unverified":
      "0", "restarts": "0", "servo_clamps": "0", "state": "done", "tick": "2999",
      "timing": "lockstep"}}'
    flv_ros.parameters: "# file: /work/wt/estgap/config/flv_ros.yaml\n# Default parameters
      of the flv_ros nodes (ROS 2 parameter file layout).\n#   ros2 run flv_ros plant
      --ros-args --params-file config/flv_ros.yaml\n#   flv-ros node plant --ros-args
      --params-file config/flv_ros.yaml\n#   flv-ros launch --params config/flv_ros.yaml\n\
      # Every value here equals the node's built-in default; ranges and meanings are
      in the\n# parameter descriptors (`ros2 param describe /plant rate_hz`) and docs/topics.md.\n\
      /**:\n  ros__parameters:\n    rate_hz: 500.0          # graph rate, Hz [10,
      5000]\n    timing: real-time       # real-time | lockstep\n    vehicle_file:
      \"\"        # empty: the packaged default vehicle\n    scenario_file: \"\" \
      \      # empty: the packaged default scenario\n    qos_depth: 1000         #
      queue depth of the loop topics [10, 100000]\n    executor: events        # events
      | single\nplant:\n  ros__parameters:\n    duration_s: 0.0         # simulated
      run length, s; 0: the scenario's\n    start_timeout_s: 60.0   # longest wait
      for the graph before tick 0, s\n    settle_s: 0.2           # wait after all
      peers are ready, s\n    exit_when_done: true\n    wait_for: ins,controller\n\
      \    hold_for_restarts: false  # lockstep: hold at node_restart faults (flv-ros
      launch sets it)\n# ins, estimator: the common parameters only\ncontroller:\n\
      \  ros__parameters:\n    vibration_control: none # none | proposed | notch |
      adaptive-notch (as registered)\n"
    flv_ros.rate_hz: '500.0'
    flv_ros.recorder: '{"bag_path": "/work/wt/estgap/tests/data/golden_proposed",
      "chunk_kb": 256, "compression": "zstd", "contract_file": "", "discovery_period_s":
      0.2, "duration_s": 6.0, "executor": "events", "flush_interval_s": 0.5, "min_free_mb":
      50.0, "params_files": "/work/wt/estgap/config/flv_ros.yaml", "qos_depth": 1000,
      "queue_depth": 5000, "rate_hz": 500.0, "record_all": false, "scenario_file":
      "", "storage": "mcap", "timing": "lockstep", "topics": "", "vehicle_file": "",
      "vibration_control": "proposed"}'
    flv_ros.scenario_file: /work/wt/estgap/flv_ros/data/scenario_default.yaml
    flv_ros.scenario_yaml: "# Default scenario: 20 s through max-q with time-varying
      bending frequencies.\n# Times are scenario seconds (0 = start of the run); angles
      in rad.\nname: maxq-20s\nduration_s: 20.0\nflight_time_start_s: 60.0     # flight
      time at the start of the run, s\nrate_hz: 500.0                # graph / simulation
      rate, Hz\nseed: 7\nsettle_s: 5.0                 # metrics are computed after
      this time\nprogram:                      # commanded attitude (perturbation
      from the nominal trajectory)\n  t_s: [0.0, 2.0, 6.0, 20.0]\n  pitch_rad: [0.0,
      0.0, 0.03, 0.03]\n  yaw_rad: [0.0, 0.0, 0.0, 0.0]\nwind:\n  gusts:\n    - {plane:
      pitch, start_s: 8.0, duration_s: 1.5, amplitude_rad: 0.01}\n    - {plane: yaw,
      start_s: 12.0, duration_s: 1.0, amplitude_rad: -0.008}\n  turbulence_rad: 0.002\
      \       # RMS wind angle of first-order turbulence\n  turbulence_tau_s: 0.5\n\
      modal_excitation: [0.02, 0.02, 0.02]   # RMS buffet force per mode, m/s^2 (white,
      per tick)\nsensor:\n  rate_noise_rad_s: 2.0e-4\n  angle_noise_rad: 2.0e-5\n\
      \  rate_bias_rad_s: 0.0\n  quantization_rad_s: 0.0\n  latency_samples: 0\n"
    flv_ros.timing_mode: lockstep
    flv_ros.vehicle_file: /work/wt/estgap/flv_ros/data/vehicle_default.yaml
    flv_ros.vehicle_yaml: "# Default vehicle of flv_ros: a two-stage-class flexible
      launch vehicle, first-stage\n# flight from lift-off to burnout.  Sized after
      the public references of DESIGN.md §2\n# (Greensite's NASA CR-832 vehicle: first
      bending mode 16.5 rad/s at lift-off rising to\n# ~32 rad/s at burnout, zeta
      0.005, |sigma_INS| 0.125 -> 0.203 rad/m, TVC servo 70 rad/s,\n# zeta 0.7, 20
      ms delay; a three-mode multistage vehicle: 16.0, 46.5, 93.9 rad/s).\n#\n# Units:
      SI, radians.  Body x forward, pitch about y, yaw about z.  Every entry of\n\
      # `rigid` may be a scalar (constant over the flight) or a list with one value
      per\n# `flight_time_s` point; the plant interpolates linearly in flight time.\n\
      #\n# Sign conventions of Eq. (1) as written in the seed:\n#   Cz_alpha, Cy_beta\
      \  normal/side-force slopes (negative: the force opposes alpha/beta)\n#   x_ac\
      \               aerodynamic centre position relative to the CG, positive AFT
      (m);\n#                      negative = AC ahead of the CG = aerodynamically
      unstable\n#   d_x                gimbal position relative to the CG, positive
      AFT (m)\n#   C_T                thrust-vector coefficient of one actuated engine
      (N/rad)\n# Modal data per plane and mode: omega (rad/s), zeta (-), sigma = mode-shape
      slope at the\n# INS (rad/m), f = mode deflection at the gimbal (m/m), K = control
      force per unit\n# generalized mass (m/s^2 per rad of deflection per unit f).\n\
      name: flv-ref-2stage\ndescription: >\n  Reference first stage, 300 t at lift-off,
      150 s burn, aerodynamically unstable\n  through max-q (t ~ 60-90 s), three bending
      modes per plane.\nflight_time_s: [0.0, 20.0, 40.0, 60.0, 72.0, 90.0, 110.0,
      130.0, 150.0]\nrigid:\n  rho: [1.225, 0.95, 0.60, 0.30, 0.235, 0.10, 0.045,
      0.015, 0.004]    # kg/m^3\n  U0: [15.0, 150.0, 300.0, 430.0, 520.0, 700.0, 1000.0,
      1400.0, 1900.0]  # m/s\n  S: 10.2          # reference area, m^2\n  D: 3.6 \
      \          # reference length (diameter), m\n  T: [4.0e6, 4.1e6, 4.2e6, 4.35e6,
      4.4e6, 4.5e6, 4.55e6, 4.6e6, 4.6e6]   # thrust, N\n  m: [300000.0, 272000.0,
      244000.0, 216000.0, 199000.0, 174000.0, 146000.0, 118000.0, 90000.0]\n  Iy:
      [2.2e7, 2.0e7, 1.8e7, 1.6e7, 1.45e7, 1.28e7, 1.08e7, 0.88e7, 0.68e7]  # kg m^2\n\
      \  Iz: [2.2e7, 2.0e7, 1.8e7, 1.6e7, 1.45e7, 1.28e7, 1.08e7, 0.88e7, 0.68e7]\
      \  # kg m^2\n  Cz_alpha: -4.0   # 1/rad\n  Cx0: 0.35\n  Cz_q: -2.0\n  Cm_q:
      -40.0\n  Cy_beta: -4.0    # 1/rad\n  Cy_r: 2.0\n  Cn_r: -40.0\n  x_ac: [-13.0,
      -13.5, -14.0, -14.5, -15.0, -15.0, -14.5, -14.0, -13.5]   # m, + aft\n  C_T:
      [1.0e6, 1.02e6, 1.05e6, 1.09e6, 1.1e6, 1.12e6, 1.14e6, 1.15e6, 1.15e6]  # N/rad\n\
      \  d_x: [18.0, 18.2, 18.5, 18.8, 19.0, 19.3, 19.6, 20.0, 20.3]             #
      m, + aft\n# Sources of the modal numbers (issue 13):\n#   mode 1: omega 16.5
      -> 31.8 rad/s (18.9 at 72 s), zeta 0.005, sigma 0.125 -> 0.203 rad/m:\n#   \
      \  Greensite's NASA CR-832 benchmark vehicle (DESIGN.md §2).\n#   modes 2, 3:
      omega from the published three-mode vehicle (16.0 / 46.5 / 93.9 rad/s)\n#  \
      \   shifted to this vehicle (44 / 88 rad/s at lift-off) and rising with the
      burn\n#     (assumed).  zeta 0.008 / 0.010: assumed (higher modes slightly better
      damped).\n#   sigma_2, sigma_3 (0.30 -> 0.38, 0.45 -> 0.53 rad/m): ASSUMED,
      no public source.  For\n#     comparison, a uniform free-free beam normalised
      to unit deflection at the gimbal has\n#     end-station slopes in the ratio
      beta_2 L / beta_1 L = 7.853 / 4.730 = 1.66 and\n#     10.996 / 4.730 = 2.32
      to mode 1; the file's ratios (2.4, 3.6 at lift-off) are larger,\n#     i.e.
      an INS station nearer an antinode of the slope of modes 2-3 than of mode 1.\n\
      #   K_j (6, 9, 16; f_j = 1): ASSUMED.  K_j f_j = (control force per rad) phi_j(gimbal)
      / M_j\n#     with M_j the generalized mass; a uniform free-free beam (M_j =
      m / 4) would give\n#     8 C_T / m = 27 -> 102 m/s^2 per rad over the flight,
      i.e. 2-17x more.  The values are\n#     chosen so that mode 1 of the rigid autopilot
      alone carries +12 to +17 dB of loop gain\n#     at resonance (unstable without
      vibration control: the case the bench studies) and\n#     modes 2-3 are marginal;
      the benchmark vehicle (vehicle_benchmark.yaml) keeps them.\nmodes:\n  pitch:\n\
      \    - omega: [16.5, 17.2, 17.9, 18.5, 18.9, 20.5, 23.5, 27.5, 31.8]\n     \
      \ zeta: 0.005\n      sigma: [-0.125, -0.134, -0.144, -0.154, -0.160, -0.170,
      -0.182, -0.193, -0.203]\n      f: 1.0\n      K: 6.0\n    - omega: [44.0, 45.0,
      46.0, 46.8, 47.5, 49.0, 51.5, 54.0, 57.0]\n      zeta: 0.008\n      sigma: [0.30,
      0.31, 0.32, 0.33, 0.34, 0.35, 0.36, 0.37, 0.38]\n      f: 1.0\n      K: 9.0\n\
      \    - omega: [88.0, 90.0, 92.0, 93.5, 94.5, 97.0, 100.0, 104.0, 108.0]\n  \
      \    zeta: 0.010\n      sigma: [0.45, 0.46, 0.47, 0.48, 0.49, 0.50, 0.51, 0.52,
      0.53]\n      f: 1.0\n      K: 16.0\n  yaw:\n    - omega: [16.6, 17.3, 18.0,
      18.6, 19.0, 20.6, 23.6, 27.6, 31.9]\n      zeta: 0.005\n      sigma: [-0.125,
      -0.134, -0.144, -0.154, -0.160, -0.170, -0.182, -0.193, -0.203]\n      f: 1.0\n\
      \      K: 6.0\n    - omega: [44.2, 45.2, 46.2, 47.0, 47.7, 49.2, 51.7, 54.2,
      57.2]\n      zeta: 0.008\n      sigma: [0.30, 0.31, 0.32, 0.33, 0.34, 0.35,
      0.36, 0.37, 0.38]\n      f: 1.0\n      K: 9.0\n    - omega: [88.3, 90.3, 92.3,
      93.8, 94.8, 97.3, 100.3, 104.3, 108.3]\n      zeta: 0.010\n      sigma: [0.45,
      0.46, 0.47, 0.48, 0.49, 0.50, 0.51, 0.52, 0.53]\n      f: 1.0\n      K: 16.0\n\
      servo:\n  omega_n: 70.0               # rad/s\n  zeta: 0.7\n  max_deflection_rad:
      0.0873  # 5 deg\n  max_rate_rad_s: 0.5236      # 30 deg/s\n  delay_s: 0.02 \
      \              # transport delay, s\nautopilot:\n  crossover_rad_s: 2.5    \
      \    # design gain crossover of the rigid loop\n  phase_margin_deg: 40.0   \
      \   # design phase margin at that crossover\n"
    flv_ros.version: 0.1.0
    flv_ros.vibration_control: proposed
  duration:
    nanoseconds: 5998000000
  files:
  - duration:
      nanoseconds: 5998000000
    message_count: 33119
    path: golden_proposed.mcap
    starting_time:
      nanoseconds_since_epoch: 0
  message_count: 33119
  relative_file_paths:
  - golden_proposed.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 0
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 1
    topic_metadata:
      name: /flv/recorder/run_info
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 1
        durability: transient_local
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: std_msgs/msg/String
      type_description_hash: 
        RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18
  - message_count: 118
    topic_metadata:
      name: /diagnostics
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: diagnostic_msgs/msg/DiagnosticArray
      type_description_hash: 
        RIHS01_5a8a36efb05fb25070fa0fb3810290c0e6cd4862b54a8fb975a1ee8dc55a333e
  - message_count: 3000
    topic_metadata:
      name: /flv/plant/truth
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: std_msgs/msg/Float64MultiArray
      type_description_hash: 
        RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f
  - message_count: 3000
    topic_metadata:
      name: /clock
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: rosgraph_msgs/msg/Clock
      type_description_hash: 
        RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564
  - message_count: 3000
    topic_metadata:
      name: /flv/plant/deflection
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: geometry_msgs/msg/Vector3Stamped
      type_description_hash: 
        RIHS01_d4829622288cbb443886e7ea94ea5671a3b1be6bab4ad04224432a65f7d7887a
  - message_count: 3000
    topic_metadata:
      name: /flv/ins/rate
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: geometry_msgs/msg/Vector3Stamped
      type_description_hash: 
        RIHS01_d4829622288cbb443886e7ea94ea5671a3b1be6bab4ad04224432a65f7d7887a
  - message_count: 3000
    topic_metadata:
      name: /flv/ins/angle
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: geometry_msgs/msg/Vector3Stamped
      type_description_hash: 
        RIHS01_d4829622288cbb443886e7ea94ea5671a3b1be6bab4ad04224432a65f7d7887a
  - message_count: 3000
    topic_metadata:
      name: /flv/ins/tick
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: std_msgs/msg/Int64MultiArray
      type_description_hash: 
        RIHS01_e60f9fe34d697f0939ad49d33158693c1277fbac0e2f04b7c2995dc21c89b422
  - message_count: 3000
    topic_metadata:
      name: /flv/estimator/modes
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: std_msgs/msg/Float64MultiArray
      type_description_hash: 
        RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f
  - message_count: 3000
    topic_metadata:
      name: /flv/estimator/tick
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: std_msgs/msg/Int64MultiArray
      type_description_hash: 
        RIHS01_e60f9fe34d697f0939ad49d33158693c1277fbac0e2f04b7c2995dc21c89b422
  - message_count: 3000
    topic_metadata:
      name: /flv/controller/command
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: geometry_msgs/msg/Vector3Stamped
      type_description_hash: 
        RIHS01_d4829622288cbb443886e7ea94ea5671a3b1be6bab4ad04224432a65f7d7887a
  - message_count: 3000
    topic_metadata:
      name: /flv/controller/tick
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: std_msgs/msg/Int64MultiArray
      type_description_hash: 
        RIHS01_e60f9fe34d697f0939ad49d33158693c1277fbac0e2f04b7c2995dc21c89b422
  - message_count: 3000
    topic_metadata:
      name: /flv/controller/frequency_in_use
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: std_msgs/msg/Float64MultiArray
      type_description_hash: 
        RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f
  version: 9
