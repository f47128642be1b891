"""g2tr_belief: uncertainty-aware grounded temporal reasoning.

Every pretrained-model answer about a recorded video is a noisy observation in a factored belief
over event time, object identity and containment; a query is answered with the MAP box at the
current (last) frame and a posterior over candidate objects.
"""

from .belief import Belief, BeliefParams, CheckpointError
from .containment import ContainmentParams, HolderBelief, containment_graph
from .likelihoods import CardError, Cards
from .observations import (
    Choice,
    ClassAnswer,
    Detections,
    EventTime,
    LogError,
    ObservationLog,
    Occluder,
    Parse,
    Track,
    VideoInfo,
    parse_log_lines,
    read_log,
    write_log,
)
from .posterior import Candidate, Posterior
from .query import Query, Relation, parse_instruction

__all__ = [
    "Belief", "BeliefParams", "CheckpointError", "ContainmentParams", "HolderBelief",
    "containment_graph", "CardError", "Cards", "Choice", "ClassAnswer", "Detections", "EventTime",
    "LogError", "ObservationLog", "Occluder", "Parse", "Track", "VideoInfo", "parse_log_lines",
    "read_log", "write_log", "Candidate", "Posterior", "Query", "Relation", "parse_instruction",
]
__version__ = "0.1.0"
