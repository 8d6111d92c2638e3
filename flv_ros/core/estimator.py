r"""Sub-band DFT adaptive estimator of the bending frequencies (DESIGN §3): public entry point.

Input: the INS rate ``q[n]`` of one plane at the graph rate ``fs`` (optionally the
actuator command ``delta[n]``, step 7).  Output per mode ``j``: the frequency estimate
``omega_hat_j`` (rad/s), the mode's amplitude in ``q`` (rad/s), a lock flag and the band
SNR (dB).  The per-sample :meth:`SubbandEstimator.update` is the reference implementation;
it is deterministic (no clock, no randomness) and uses plain Python float/complex
arithmetic, so the offline simulator and the ROS node get bit-identical results from the
same sample sequence.

Algorithm (the equations are in the docstring of the module that implements each step):

1. Rigid-body removal, a 2nd-order Butterworth high-pass
   (:mod:`flv_ros.core.subband.bank`).
2. DFT filter bank, heterodyne form: ``u_b[n] = x[n] W_N^{k_b n}``, channel low-pass
   ``h_b``, decimation by ``D`` (:mod:`flv_ros.core.subband.bank`).
2b. Neighbour cancellation ``z_b = y_b - sum_c rho_bc(w_c) y_c W_N^{(k_b - k_c) n}``
   (:mod:`flv_ros.core.subband.bank`).
3. Per-band one-pole complex linear predictor at lag ``L_b``,
   ``omega_hat_b = omega_c,b + arg(R_b) / tau_b`` (:mod:`flv_ros.core.subband.predictor`).
3b. Variable window: long-lag levels, minimum-variance choice, change detector
   (:mod:`flv_ros.core.subband.predictor`).
4. Lock detector from the lag coherence, ``band_snr = (c - |rho_n|) / (1 - c)``
   (:mod:`flv_ros.core.subband.lock`).
5. Amplitude ``A_hat = 2 sqrt(|R_b|/M) / |H_hp H_b|``
   (:mod:`flv_ros.core.subband.estimator`).
6. Fast onset path: finite-memory channels separated by ``G^-1``, noise-floor reference
   (:mod:`flv_ros.core.subband.onset`).
7. Input-output (actuator-referenced) estimate, per-band ARX fit
   (:mod:`flv_ros.core.subband.reference`).

Bands and their table rule: :mod:`flv_ros.core.subband.bands`; the options, one frozen
validated :class:`EstimatorConfig`: :mod:`flv_ros.core.subband.config`; the
construction-time tables: :mod:`flv_ros.core.subband.design`; the output record:
:mod:`flv_ros.core.subband.output`.
"""

from __future__ import annotations

from flv_ros.core.subband.bands import Band, bands_from_table
from flv_ros.core.subband.config import EstimatorConfig
from flv_ros.core.subband.estimator import SubbandEstimator
from flv_ros.core.subband.output import EstimatorOutput

__all__ = ["Band", "EstimatorConfig", "EstimatorOutput", "SubbandEstimator", "bands_from_table"]
