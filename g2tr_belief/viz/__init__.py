"""Pictures of the belief: overlay videos, plots, HTML reports and an optional Rerun sink."""
