"""g2tr_belief/tracking."""
