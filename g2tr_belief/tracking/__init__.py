"""Multi-object tracking: the box Kalman filter, gated association and the tracker."""

from g2tr_belief.tracking.association import associate, iou_matrix, mahalanobis_sq
from g2tr_belief.tracking.kalman import (
    CVModel,
    box_to_z,
    cv_model,
    predict,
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
    "predict",
    "update",
    "z_to_box",
]
