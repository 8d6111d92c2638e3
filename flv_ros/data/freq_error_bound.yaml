# L of the L1 check per flight-time point: flv-ros bound --seeds 20 (flv_ros.core.freq_bound).
# measured_max_rel: max |eps_used| from 4 s after each component came on, over the runs through t_s;
# bound_rel: rounded up to the next half percent >= 0.4 points above.
# Measured 2026-12-14 on the packaged vehicle and the controller of this commit (2 cores,
# 891 s); the runs: frozen at each t_s, the segments between points, the whole flight
# scored per segment, the default scenario; seeds 0-19, both planes.
seeds: 20
runs: 380
points:
  - {t_s: 0, bound_rel: [0.07000, 0.05000, 0.04500], measured_max_rel: [0.06317, 0.04459, 0.04046]}
  - {t_s: 20, bound_rel: [0.08000, 0.07000, 0.04500], measured_max_rel: [0.07594, 0.06168, 0.04046]}
  - {t_s: 40, bound_rel: [0.08000, 0.06500, 0.04000], measured_max_rel: [0.07594, 0.05972, 0.03529]}
  - {t_s: 60, bound_rel: [0.07500, 0.05500, 0.06000], measured_max_rel: [0.06626, 0.05067, 0.05204]}
  - {t_s: 72, bound_rel: [0.06500, 0.05500, 0.06000], measured_max_rel: [0.06005, 0.04667, 0.05516]}
  - {t_s: 90, bound_rel: [0.07000, 0.07500, 0.06000], measured_max_rel: [0.06446, 0.06721, 0.05516]}
  - {t_s: 110, bound_rel: [0.08000, 0.05500, 0.04500], measured_max_rel: [0.07155, 0.04975, 0.03804]}
  - {t_s: 130, bound_rel: [0.08000, 0.05000, 0.04500], measured_max_rel: [0.07155, 0.04574, 0.03804]}
  - {t_s: 150, bound_rel: [0.06000, 0.04500, 0.06000], measured_max_rel: [0.05230, 0.03867, 0.05240]}
