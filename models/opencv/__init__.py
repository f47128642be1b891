"""Real pixel models on OpenCV and numpy: video reading, table and wood, background, hands and
arms, objects, colours, and :func:`observe_video` which turns a video file into observation
records. Nothing here reads ground truth."""

from .colors import COLOR_NAMES, appearance, color_names
from .hands import HandFrame, detect_hands, skin_mask
from .objects import ObjectBlob
from .observe import (
                      HAND_SOURCE,
                      OBJECT_SOURCE,
                      Interaction,
                      Perception,
                      observe_clip,
                      observe_video,
                      to_records,
)
from .table import WoodModel, fit_wood, object_evidence, table_region, to_lab
from .video import Clip, VideoReadError, read_video

__all__ = ["COLOR_NAMES", "appearance", "color_names", "HandFrame", "detect_hands", "skin_mask",
           "ObjectBlob", "HAND_SOURCE", "OBJECT_SOURCE", "Interaction", "Perception",
           "observe_clip", "observe_video", "to_records", "WoodModel", "fit_wood",
           "object_evidence", "table_region", "to_lab", "Clip", "VideoReadError", "read_video"]
