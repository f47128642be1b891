"""Every tunable of the belief in one place: :class:`BeliefParams`."""

from __future__ import annotations

from dataclasses import dataclass, field

from .arrival import ArrivalParams
from .containment import ContainmentParams
from .interaction import SegmentParams
from .lookalikes import LookalikeParams
from .plural import PluralParams
from .posterior import PosteriorParams
from .stitching import StitchParams
from .tracking.tracker import TrackerParams

__all__ = ["BeliefParams"]


@dataclass(frozen=True, slots=True)
class BeliefParams:
    """Every tunable of the belief in one place."""

    # hands start and stop objects abruptly (a rub reverses 10 times a second): more
    # acceleration noise than the tracker's default for smoothly driven targets
    tracker: TrackerParams = field(default_factory=lambda: TrackerParams(accel_std_pos=0.05))
    segments: SegmentParams = field(default_factory=SegmentParams)
    containment: ContainmentParams = field(default_factory=ContainmentParams)
    posterior: PosteriorParams = field(default_factory=PosteriorParams)
    run_match_iou: float = 0.5  # a tracker-run box this close to a detection is that detection
    min_track_seen: int = 2  # tracks seen fewer times are clutter, not candidates
    stitch: bool = True  # join fragments of one object offline (see stitching.py)
    # a single sighting after this many unseen detector frames, alone again after it, is taken
    # for clutter that hit a dormant track rather than the object coming back
    isolated_gap: int = 5
    stitching: StitchParams = field(default_factory=StitchParams)
    arrival: ArrivalParams = field(default_factory=ArrivalParams)
    # the particle set where the factored holders are ambiguous (lookalikes.py)
    lookalikes: LookalikeParams = field(default_factory=LookalikeParams)
    # plural requests' membership model, count prior and set p map (plural.py)
    plural: PluralParams = field(default_factory=PluralParams)
