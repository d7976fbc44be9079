"""Control-model predictions for scenarios (python-control; pure functions, no CAN).

Import this package only where the analysis is wanted: python-control and scipy are slow
to import, and inside the test VM very slow. The submodules import python-control lazily.

    predict(scn)             -> Prediction (sampled-data model first, continuous variants)
    step_response(scn, t)    -> (t, F_res) on the tick grid, as the recorder stores it
    freq_response(scn, w)    -> (|F_res/F_cmd|, phase deg)
    mass_boundary(scn)       -> eq. (13) limit on Mn_rfob and the exact ones from the poles
    table2_environment()     -> the stiffness and damping assumed for the paper's Table 2
"""

from hil.analysis.metrics import LoopMargins, StepMetrics, loop_margins, step_metrics
from hil.analysis.model import CONTINUOUS, LOOPS, SAMPLED, ModelParams, closed_loop, open_loop
from hil.analysis.response import (
    ModelPrediction,
    Prediction,
    freq_response,
    mass_boundary,
    predict,
    step_response,
)

__all__ = [
    "CONTINUOUS",
    "LOOPS",
    "SAMPLED",
    "LoopMargins",
    "ModelParams",
    "ModelPrediction",
    "Prediction",
    "StepMetrics",
    "closed_loop",
    "freq_response",
    "loop_margins",
    "mass_boundary",
    "open_loop",
    "predict",
    "step_metrics",
    "step_response",
]
