"""Offline analysis of the frozen-time loops (``flv-ros analyze``).

Modules: :mod:`.margins` (rigid gain/phase/delay margins, flex-mode margins, modal
damping), :mod:`.h2` (buffet response), :mod:`.l1_norm` and :mod:`.l1` (the L1
small-gain check of the proposed control), :mod:`.records` (one record per design and
flight-time point).  The names below are the package's public interface.
"""

from flv_ros.core.analysis.h2 import BuffetResponse, buffet_loop, buffet_response
from flv_ros.core.analysis.l1 import (
    ACQUISITION_S,
    FREQ_ERROR_BOUND,
    FREQ_ERROR_BOUND_20DB,
    FREQ_ERROR_BOUND_CL,
    L1_GRID,
    ExactL1,
    controller_at,
    eigen_check_eps,
    exact_l1,
    frequency_error_loop,
    l1_loop,
    structured_l1,
)
from flv_ros.core.analysis.l1_norm import L1_TAIL_REL, FactoredLoop, impulse_response, l1_norm
from flv_ros.core.analysis.margins import (
    Margins,
    flex_bands,
    flex_margins,
    margins,
    modal_damping,
    spectral_radius,
)
from flv_ros.core.analysis.records import analyze, dynamic_pressure, requirement_fields

__all__ = [
    "ACQUISITION_S", "FREQ_ERROR_BOUND", "FREQ_ERROR_BOUND_20DB", "FREQ_ERROR_BOUND_CL",
    "L1_GRID", "L1_TAIL_REL", "BuffetResponse", "ExactL1",
    "FactoredLoop", "Margins", "analyze", "buffet_loop", "buffet_response", "controller_at",
    "dynamic_pressure", "eigen_check_eps", "exact_l1", "flex_bands", "flex_margins",
    "frequency_error_loop", "impulse_response", "l1_loop", "l1_norm", "margins",
    "modal_damping", "requirement_fields", "spectral_radius", "structured_l1",
]
