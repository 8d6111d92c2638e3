"""Sub-band DFT adaptive estimator of the bending frequencies, one module per part.

The public entry point is :mod:`flv_ros.core.estimator`; the modules here are:

- :mod:`.bands` -- band definition and the rule deriving bands from a modal table;
- :mod:`.config` -- :class:`~.config.EstimatorConfig`, the options, frozen and validated;
- :mod:`.design` -- construction-time tables: bands checked, channels designed;
- :mod:`.bank` -- DFT filter bank: high-pass, heterodyne channels, twiddle table,
  decimation, neighbour cancellation (steps 1, 2, 2b);
- :mod:`.predictor` -- per-band one-pole predictor and its variable window levels with the
  change detector (steps 3, 3b), the optional transient annihilator;
- :mod:`.lock` -- lock detector (step 4);
- :mod:`.onset` -- fast onset path (step 6);
- :mod:`.reference` -- actuator-referenced input-output fit (step 7);
- :mod:`.linalg` -- small complex linear algebra of steps 6 and 7;
- :mod:`.output` -- the output record;
- :mod:`.estimator` -- :class:`~.estimator.SubbandEstimator`, which composes them
  (and the amplitude, step 5);
- :mod:`.tracker` -- the frequency tracker on top of the estimator's output: held ratio
  on the model's schedule, ratio filter, frequency-locked loop (the tracked frequency
  omega_track the control acts at), with :mod:`.first_lock`, its first-lock periodogram.
"""
