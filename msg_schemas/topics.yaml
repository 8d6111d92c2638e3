# flv_ros topic contract (DESIGN §6).  The graph tests hold the live graph to this file;
# docs/topics.md is generated from it (python -m flv_ros.tools.topics_doc).
#
# Conventions
#   * SI units, radians (REP 103).  Pitch about body y, yaw about body z.
#   * Every sample message carries the simulation time of its sample, t_k = k / rate_hz,
#     in both timing modes (stamp or, for arrays, data[0]); the plant publishes /clock.
#   * Vector3 pairs: y = pitch plane, z = yaw plane, x = unused (0).
#   * Float64MultiArray bundles: data[0:layout.data_offset] is the sample header, then a
#     row-major (plane, field) array; plane 0 = pitch, 1 = yaw.  Each dimension's label
#     names its entries and units (and the header), so ros2 topic echo reads as is.
#   * Physical topics carry physical quantities only.  The integrity data (digests that
#     bind a message to its producer's tick and values) travel on the tick-marker topics
#     (std_msgs/Int64MultiArray, one dimension labelled with the entries' names):
#     /flv/ins/tick, /flv/estimator/tick, /flv/controller/tick.
#   * Version 3 (this file): markers as labelled Int64MultiArray, estimate labelled and
#     physical only, its omega_hat the estimator's tracked frequency (the one the proposed
#     control acts at) with the sub-band estimate and the acquired flag beside it.  Bags of
#     version 2 (the estimate's 4 quantities, omega_hat the sub-band's) and 1 (digests
#     inside the physical fields) are read by flv_ros.wire.legacy (scoring, replay).
version: 3
rate_hz: 500.0            # parameter rate_hz of every node
frame_id: flv_body
qos:
  loop:       {reliability: reliable, durability: volatile, history: keep_last, depth: 1000}
  clock:      {reliability: reliable, durability: volatile, history: keep_last, depth: 1000}  # the plant's; readers keep 10
  diagnostics: {reliability: reliable, durability: volatile, history: keep_last, depth: 100}
topics:
  - name: /clock
    type: rosgraph_msgs/msg/Clock
    publisher: plant
    subscribers: [ins, estimator, controller]   # with use_sim_time (lockstep)
    rate: graph
    qos: clock
    fields:
      clock: {units: s, meaning: "t_k of the tick the plant is on (sim time)"}

  - name: /flv/plant/truth
    type: std_msgs/msg/Float64MultiArray
    publisher: plant
    subscribers: [ins]
    rate: graph
    qos: loop
    stamp: data[0]
    layout:
      data_offset: 3
      header:
        - {index: 0, name: t, units: s, meaning: "sample time t_k"}
        - {index: 1, name: k, units: "1", meaning: "tick (integer-valued float64)"}
        - {index: 2, name: flight_time, units: s, meaning: "flight time of the sample"}
      dims:
        - {label: "plane [pitch, yaw] (data[0:3] = t_k s, k, flight_time s)", size: 2, stride: 36}
        - {label: "field [alpha rad, q rad/s, theta rad, g1 m, g2 m, g3 m, g1_dot m/s, g2_dot m/s, g3_dot m/s, omega1 rad/s, omega2 rad/s, omega3 rad/s, sigma1 rad/m, sigma2 rad/m, sigma3 rad/m, delta rad, delta_rate rad/s, wind rad]", size: 18, stride: 18}
      fields:
        - {index: 0, name: alpha, units: rad, meaning: "angle of attack (yaw plane: sideslip)"}
        - {index: 1, name: q, units: rad/s, meaning: "rigid body rate q_r (yaw: r_r)"}
        - {index: 2, name: theta, units: rad, meaning: "rigid attitude theta_r (yaw: psi_r)"}
        - {index: 3, name: g1, units: m, meaning: "modal coordinate, mode 1"}
        - {index: 4, name: g2, units: m, meaning: "modal coordinate, mode 2"}
        - {index: 5, name: g3, units: m, meaning: "modal coordinate, mode 3"}
        - {index: 6, name: g1_dot, units: m/s, meaning: "modal velocity, mode 1"}
        - {index: 7, name: g2_dot, units: m/s, meaning: "modal velocity, mode 2"}
        - {index: 8, name: g3_dot, units: m/s, meaning: "modal velocity, mode 3"}
        - {index: 9, name: omega1, units: rad/s, meaning: "true modal frequency, mode 1"}
        - {index: 10, name: omega2, units: rad/s, meaning: "true modal frequency, mode 2"}
        - {index: 11, name: omega3, units: rad/s, meaning: "true modal frequency, mode 3"}
        - {index: 12, name: sigma1, units: rad/m, meaning: "mode slope at the INS, mode 1"}
        - {index: 13, name: sigma2, units: rad/m, meaning: "mode slope at the INS, mode 2"}
        - {index: 14, name: sigma3, units: rad/m, meaning: "mode slope at the INS, mode 3"}
        - {index: 15, name: delta, units: rad, meaning: "actual (servo) deflection"}
        - {index: 16, name: delta_rate, units: rad/s, meaning: "actual deflection rate"}
        - {index: 17, name: wind, units: rad, meaning: "wind angle (gusts + turbulence)"}

  - name: /flv/plant/deflection
    type: geometry_msgs/msg/Vector3Stamped
    publisher: plant
    subscribers: []
    rate: graph
    qos: loop
    stamp: header.stamp
    fields:
      vector.y: {units: rad, meaning: "actual pitch deflection delta (truth)"}
      vector.z: {units: rad, meaning: "actual yaw deflection (truth)"}

  - name: /flv/ins/rate
    type: geometry_msgs/msg/Vector3Stamped
    publisher: ins
    subscribers: [estimator, controller]
    rate: graph
    qos: loop
    stamp: header.stamp
    fields:
      vector.y: {units: rad/s, meaning: "measured pitch rate q_T = q_r - q_b + noise (Eq. 3)"}
      vector.z: {units: rad/s, meaning: "measured yaw rate r_T"}

  - name: /flv/ins/angle
    type: geometry_msgs/msg/Vector3Stamped
    publisher: ins
    subscribers: [controller]
    rate: graph
    qos: loop
    stamp: header.stamp
    fields:
      vector.y: {units: rad, meaning: "measured pitch attitude theta_T = theta_r - theta_b + noise"}
      vector.z: {units: rad, meaning: "measured yaw attitude psi_T"}

  - name: /flv/ins/tick
    type: std_msgs/msg/Int64MultiArray
    publisher: ins
    subscribers: [estimator, controller]
    rate: graph
    qos: loop
    stamp: data[0]           # the tick k (no header: t_k = k / rate_hz)
    meaning: >-
      Per-tick marker of the INS, published after that tick's /flv/ins/rate and
      /flv/ins/angle (or alone when the INS delivered no sample: a dropout).  It clocks
      the estimator and the controller: tick k is produced once marker k and the sample
      it announces are held (no wall-clock timeout in lockstep), so a dropout still yields
      an estimate and a command for tick k.  data[2] binds the marker to the exact
      messages it announces: a consumer takes, for tick k, the first marker that verifies
      (a dropout marker carrying its tick's digest, or a delivered one together with the
      first queued rate/angle message stamped data[1] whose values match the digest's
      half for that topic), so a foreign message stamped with a pending tick is never
      paired in place of the INS's; anything else is foreign input.
    layout:
      data_offset: 0
      dims: [{label: "[k, sample_k (-1: dropout), digest of rate and angle]", size: 3, stride: 3}]
      fields:
        - {index: 0, name: k, units: "1", meaning: "tick k the INS handled"}
        - {index: 1, name: sample_k, units: "1", meaning: "tick of the sample sent on /flv/ins/rate and /flv/ins/angle for tick k (k - latency; the previous sample's tick when the sensor is stuck); -1: none (dropout)"}
        - {index: 2, name: digest, units: "1", meaning: "flv_ros.wire.digest.marker_digest (< 2**52): delivered: crc(rate) * 2**26 + crc(angle), each the low 26 bits of the CRC-32 of (topic tag, k, sample_k, that message's vector.y and vector.z as float64 bits); dropout: the CRC-32 of (tag, k)"}

  - name: /flv/estimator/modes
    type: std_msgs/msg/Float64MultiArray
    publisher: estimator
    subscribers: [controller]      # when the vibration-control mode needs the estimator
    rate: graph
    qos: loop
    stamp: data[0]
    meaning: >-
      Both planes' estimator outputs for tick k = round(data[0] rate_hz), physical values
      only; the layout's dimension labels name the entries.  The controller takes, for
      tick k, the first estimate whose digest the estimator's marker /flv/estimator/tick
      of tick k carries, so a foreign estimate stamped with a pending tick is never used
      in place of the estimator's (foreign_unverified).  The count of rejected samples is
      on /diagnostics (estimator rejected_*).  omega_hat is the estimator's tracked
      frequency (flv_ros.core.subband.tracker: first-lock periodogram, held ratio on the
      model's schedule, ratio filter, frequency-locked loop), omega_subband the sub-band
      estimate under it.  Bags of layout version 2 have 25 values (omega_hat, amplitude,
      snr_db, lock per plane, omega_hat the sub-band's), version 1 29 (header t, k,
      digest; a 13th field "rejected" per plane), version 0 28 (no digest); the bag
      scoring and the replay read all three.
    layout:
      data_offset: 1
      header:
        - {index: 0, name: t, units: s, meaning: "t_k of the tick the estimate is for"}
      dims:
        - {label: "plane [pitch, yaw] (data[0] = t_k, s)", size: 2, stride: 36}
        - {label: "quantity [omega_hat rad/s (tracked), omega_subband rad/s, amplitude rad/s, snr_db dB, lock 1/0, acquired 1/0]", size: 6, stride: 18}
        - {label: "mode [1, 2, 3]", size: 3, stride: 3}
      fields:
        - {index: 0, name: omega_hat1, units: rad/s, meaning: "tracked frequency (the estimator's omega_hat, the one the proposed control acts at; the sub-band estimate before a first lock), mode 1"}
        - {index: 1, name: omega_hat2, units: rad/s, meaning: "tracked frequency (the estimator's omega_hat, the one the proposed control acts at; the sub-band estimate before a first lock), mode 2"}
        - {index: 2, name: omega_hat3, units: rad/s, meaning: "tracked frequency (the estimator's omega_hat, the one the proposed control acts at; the sub-band estimate before a first lock), mode 3"}
        - {index: 3, name: omega_subband1, units: rad/s, meaning: "the sub-band estimator's own frequency estimate, mode 1"}
        - {index: 4, name: omega_subband2, units: rad/s, meaning: "the sub-band estimator's own frequency estimate, mode 2"}
        - {index: 5, name: omega_subband3, units: rad/s, meaning: "the sub-band estimator's own frequency estimate, mode 3"}
        - {index: 6, name: amplitude1, units: rad/s, meaning: "mode amplitude in q_T, mode 1"}
        - {index: 7, name: amplitude2, units: rad/s, meaning: "mode amplitude in q_T, mode 2"}
        - {index: 8, name: amplitude3, units: rad/s, meaning: "mode amplitude in q_T, mode 3"}
        - {index: 9, name: snr_db1, units: dB, meaning: "band SNR, mode 1"}
        - {index: 10, name: snr_db2, units: dB, meaning: "band SNR, mode 2"}
        - {index: 11, name: snr_db3, units: dB, meaning: "band SNR, mode 3"}
        - {index: 12, name: lock1, units: "1", meaning: "1.0 locked, 0.0 not, mode 1"}
        - {index: 13, name: lock2, units: "1", meaning: "1.0 locked, 0.0 not, mode 2"}
        - {index: 14, name: lock3, units: "1", meaning: "1.0 locked, 0.0 not, mode 3"}
        - {index: 15, name: acquired1, units: "1", meaning: "1.0 the tracker has taken its first lock, 0.0 not, mode 1"}
        - {index: 16, name: acquired2, units: "1", meaning: "1.0 the tracker has taken its first lock, 0.0 not, mode 2"}
        - {index: 17, name: acquired3, units: "1", meaning: "1.0 the tracker has taken its first lock, 0.0 not, mode 3"}

  - name: /flv/estimator/tick
    type: std_msgs/msg/Int64MultiArray
    publisher: estimator
    subscribers: [controller]      # when the vibration-control mode needs the estimator
    rate: graph
    qos: loop
    stamp: data[0]
    meaning: >-
      The estimator's marker of tick k, published right after /flv/estimator/modes of
      tick k: binds that estimate to its tick and values.
    layout:
      data_offset: 0
      dims: [{label: "[k, digest of /flv/estimator/modes k]", size: 2, stride: 2}]
      fields:
        - {index: 0, name: k, units: "1", meaning: "tick k"}
        - {index: 1, name: digest, units: "1", meaning: "flv_ros.wire.layouts.estimate_digest_of (< 2**32): the CRC-32 of (tag, k, the float64 bits of the estimate's data in order)"}

  - name: /flv/controller/command
    type: geometry_msgs/msg/Vector3Stamped
    publisher: controller
    subscribers: [plant]
    rate: graph
    qos: loop
    stamp: header.stamp      # t_k of the tick it answers (the INS marker's tick)
    meaning: >-
      The controller's command for tick k.  The plant uses a command only if it is
      finite, stamped with the tick due and the controller's marker /flv/controller/tick
      of that tick carries its digest, so a foreign command stamped with the tick due is
      rejected (rejected_unverified).
    fields:
      vector.x: {units: "1", meaning: "unused (roll), 0"}
      vector.y: {units: rad, meaning: "pitch deflection command delta"}
      vector.z: {units: rad, meaning: "yaw deflection command"}

  - name: /flv/controller/tick
    type: std_msgs/msg/Int64MultiArray
    publisher: controller
    subscribers: [plant]
    rate: graph
    qos: loop
    stamp: data[0]
    meaning: >-
      The controller's marker of tick k, published right after /flv/controller/command of
      tick k: binds that command to its tick and values.  The plant holds commands and
      markers of a pending tick until a pair verifies (either arrival order).
    layout:
      data_offset: 0
      dims: [{label: "[k, digest of /flv/controller/command k]", size: 2, stride: 2}]
      fields:
        - {index: 0, name: k, units: "1", meaning: "tick k"}
        - {index: 1, name: digest, units: "1", meaning: "flv_ros.wire.digest.command_digest (< 2**26): the low 26 bits of the CRC-32 of (tag, k, the command's vector.y and vector.z as float64 bits)"}

  - name: /flv/controller/frequency_in_use
    type: std_msgs/msg/Float64MultiArray
    publisher: controller
    subscribers: []                # recorded; no node consumes it
    rate: graph              # proposed mode; none in the others
    qos: loop
    stamp: data[0]
    meaning: >-
      The frequency each vibration-control component acts at in the command of tick k,
      published right after that command in proposed mode (0.0 = that component is
      off); in the other modes the publisher exists but is silent.  Its error
      eps_j = omega_used_j / omega_j - 1 is what the L1 check's bound covers; the bag
      scoring reports it as used_freq_error_rel, as flv-ros sim does.
    layout:
      data_offset: 2
      header:
        - {index: 0, name: t, units: s, meaning: "t_k of the tick"}
        - {index: 1, name: k, units: "1", meaning: "tick k"}
      dims:
        - {label: "plane [pitch, yaw] (data[0:2] = t_k s, k)", size: 2, stride: 6}
        - {label: "field [omega_used1 rad/s (0: off), omega_used2 rad/s (0: off), omega_used3 rad/s (0: off)]", size: 3, stride: 3}
      fields:
        - {index: 0, name: omega_used1, units: rad/s, meaning: "frequency in use, mode 1 (0: off)"}
        - {index: 1, name: omega_used2, units: rad/s, meaning: "frequency in use, mode 2 (0: off)"}
        - {index: 2, name: omega_used3, units: rad/s, meaning: "frequency in use, mode 3 (0: off)"}

  - name: /diagnostics
    type: diagnostic_msgs/msg/DiagnosticArray
    publisher: [plant, ins, estimator, controller]
    subscribers: [plant]       # the start handshake and the restart hold
    rate: 1.0                  # Hz per node, on every change of readiness, and at shutdown
    qos: diagnostics
    stamp: header.stamp        # node clock (sim time in lockstep)
    meaning: >-
      Health of every node, one DiagnosticStatus per node (the ROS convention).  All
      counters are totals since the node started; values are strings (KeyValue).
      level: OK normally, WARN while the controller is degraded (stale input).
      rejected_*: samples the core's input guard (or the plant/INS) refused, by reason;
      foreign_*: messages on the graph's topics that are not part of the stream and
      were dropped before the core (foreign publishers, forged stamps); unverified: an
      INS tick marker whose digest does not verify, an INS sample with the stamp of the
      one used but other values, (controller) an estimate or estimator marker left
      unmatched, or (plant) a command no controller marker vouches for; (plant)
      foreign_markers: controller markers malformed, not for a pending tick, or unmatched.
    fields:
      status[].name: {meaning: "'flv_ros: <node>'"}
      status[].hardware_id: {meaning: "'flv_ros'"}
      status[].message: {meaning: "'running', 'waiting for peers', or 'degraded: ...' (controller)"}
      status[].values: {meaning: "key/value pairs, listed per node under values"}
    values:
      all: [ready, inputs_matched, outputs_matched, timing, rate_hz, instance (pid-start ns; a restarted node has a new one)]
      plant: [tick, n_ticks, state (waiting|running|holding|done), commands (used), 'late_commands (real time: tick advanced without its command)', 'overruns (real time: timer calls later than one period)', command_clamps, servo_clamps (actuator limits), rejected_nonfinite, rejected_stale, rejected_future (commands not for the tick due), rejected_unverified (a command without its marker), foreign_markers, restarts (restart holds completed)]
      ins: [ticks, samples, dropouts, rejected_shape, rejected_nonfinite, rejected_stale, rejected_future (truth messages refused), overruns (handler longer than one period)]
      estimator: [ticks, rejected_missing, rejected_nonfinite, rejected_stale, rejected_future, rejected_shape (input guard), foreign_shape, foreign_nonfinite, foreign_stale, foreign_future, foreign_unverified, locked_pitch, locked_yaw (modes locked now), lock_acquired, lock_lost (transitions), overruns, max_tick_ms, last_tick]
      controller: [commands, 'watchdog_ticks (real time: ticks produced with no INS marker)', rejected_missing, rejected_nonfinite, rejected_stale, rejected_future, rejected_shape (input guard), foreign_shape, foreign_nonfinite, foreign_stale, foreign_future, 'foreign_unverified (also estimates without their digest)', degraded (true while in the fallback), degraded_ticks, fade (weight of the vibration components 0..1), overruns, max_tick_ms, last_tick, vibration_control, needs_estimator]
