"""The belief engine's likelihood cards for the simulated models, read off their noise cards.

The engine treats each model answer with a likelihood (``g2tr_belief.likelihoods.Cards``); a user
with real models calibrates those on validation data. For the simulated models of
``models/cards`` the figures are known, so the engine's cards are derived from them here, in one
place, with the reason for each mapping. Nothing here reads a scene's truth.
"""

from __future__ import annotations

import math

from g2tr_belief.likelihoods import Cards

from .cards import ModelCards, load_cards

__all__ = ["engine_cards"]


def engine_cards(cards: ModelCards | None = None) -> Cards:
    """Engine cards matching the simulated models' noise cards."""
    c = cards or load_cards()
    ev, vlm, gd, desc = c.event_localizer, c.vlm, c.grounder, c.describe_grounder
    # The localizer answers a whole second: its error is the rounding (uniform, sd 1/sqrt(12) s)
    # plus its jitter; a wrong answer (another interaction, or seconds off) is the outlier
    # mass, taken at the multi-hop / multi-interaction average of the card's error rates.
    sigma = math.sqrt(ev.jitter_s ** 2 + 1.0 / 12.0)
    outlier = min(0.95, ev.base_err + 0.5 * (ev.mh_err + ev.mi_err))
    choice = 0.5 * (vlm.choice_accuracy_ss + vlm.choice_accuracy_sc)
    # The simulated chooser, like G2TR's, is shown frames around an event localised for every
    # instruction: for one with no verb it answers about the wanted object's last interaction
    # (models.simulated._Sim.intended), always.
    tied = 1.0
    referring = desc.accuracy_ss * ev.describe_accuracy
    return Cards.from_dict({
        "event_time": {"sigma_s": sigma, "outlier_p": outlier},
        "choice": {"accuracy": choice, "about_last_event": tied},
        "class": {"accuracy": vlm.class_accuracy},
        "detector": {"p_detect": gd.p_detect, "label_accuracy": gd.dense_label_accuracy,
                     "clutter_per_frame": gd.dense_clutter_rate,
                     "referring_accuracy": referring},
        "occluder": {"accuracy": vlm.occluder_accuracy},
    })
