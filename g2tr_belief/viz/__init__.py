"""Pictures of the belief: overlay videos, plots, HTML reports and an optional Rerun sink.

- :func:`replay` (``timeline``): what the belief held at every frame, and prefix posteriors;
- :func:`write_overlay` / :class:`OverlayRenderer` (``overlay``): the overlay video;
- ``plots``: event time, identity over time, containment graph, reliability diagrams;
- ``report``: self-contained HTML run pages and experiment indexes;
- :func:`write_sinks` (``sinks``): what ``--overlay`` / ``--rerun`` on the command line call;
- ``rerun_sink``: the ``.rrd`` writer (needs the optional ``rerun-sdk``).
"""

from .overlay import OverlayError, OverlayRenderer, OverlayStyle, write_overlay
from .plots import (
                    PlotError,
                    Reliability,
                    plot_containment,
                    plot_event_time,
                    plot_identity,
                    plot_reliability,
                    reliability,
)
from .progress import bars_enabled, progress
from .report import RunSection, index_page, run_page, write_page
from .sinks import write_sinks
from .timeline import FrameState, Timeline, prefix_log, replay

__all__ = [
    "FrameState", "Timeline", "replay", "prefix_log", "OverlayError", "OverlayRenderer",
    "OverlayStyle", "write_overlay", "PlotError", "Reliability", "reliability", "plot_event_time",
    "plot_identity", "plot_containment", "plot_reliability", "RunSection", "run_page",
    "index_page", "write_page", "progress", "bars_enabled", "write_sinks",
]
