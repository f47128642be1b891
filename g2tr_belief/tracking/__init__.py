"""Multi-object tracking: batched Kalman functions, gated association and the tracker."""

from g2tr_belief.tracking.association import associate, iou_matrix, mahalanobis_sq, nll_cost
from g2tr_belief.tracking.kalman import (
    CVModel,
    box_to_z,
    cv_model,
    measurement_cov,
    predict,
    rts_smooth,
    update,
    z_to_box,
)
from g2tr_belief.tracking.tracker import (
    MultiObjectTracker,
    RunSwitch,
    StepResult,
    TrackerError,
    TrackerParams,
    TrackHistory,
    TrackStatus,
)

__all__ = [
    "MultiObjectTracker",
    "RunSwitch",
    "StepResult",
    "TrackerError",
    "TrackerParams",
    "TrackHistory",
    "TrackStatus",
    "CVModel",
    "associate",
    "box_to_z",
    "cv_model",
    "iou_matrix",
    "mahalanobis_sq",
    "measurement_cov",
    "nll_cost",
    "predict",
    "rts_smooth",
    "update",
    "z_to_box",
]
