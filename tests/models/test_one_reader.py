"""One reader of versioned JSON (g2tr_belief.versioned) and one card machinery (g2tr_belief.cards)
for the engine's and the models' files: the same rules and words."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from g2tr_belief.likelihoods import CardError, Cards
from g2tr_belief.observations import LogError, record_from_dict


def test_every_reader_uses_the_same_version_rule(tmp_path: Path) -> None:
    """The log's video line, the likelihood cards, the noise cards, truth and items: a newer
    version is refused with the same words, in the reader's own error."""
    from models.cards import CARD_DIR, NoiseCardError, load_card
    from models.recorded import RecordedError, load_items
    from models.truth import TruthError, truth_from_dict

    newer = "version 2 is newer than this reader"
    with pytest.raises(LogError, match=f"field 'format': {newer} \\(g2tr-log/1\\)"):
        record_from_dict({"kind": "video", "format": "g2tr-log/2", "fps": 10,
                          "size": [64, 48], "n_frames": 5, "current_frame": 4})
    with pytest.raises(CardError, match=f"c: format: {newer} \\(g2tr-cards/1\\)"):
        Cards.from_dict({"format": "g2tr-cards/2"}, file="c")
    card = json.loads((CARD_DIR / "sam2.json").read_text())
    (tmp_path / "sam2.json").write_text(json.dumps({**card, "format": "g2tr-noise-card/2"}))
    with pytest.raises(NoiseCardError, match=f"\\$\\.format: {newer} \\(g2tr-noise-card/1\\)"):
        load_card(tmp_path / "sam2.json")
    with pytest.raises(TruthError, match=f"t: \\$\\.format: {newer} \\(g2tr-truth/1\\)"):
        truth_from_dict({"format": "g2tr-truth/2"}, file="t")
    (tmp_path / "items.json").write_text(json.dumps({"format": "g2tr-real-items/2",
                                                      "items": []}))
    with pytest.raises(RecordedError, match=f"\\$\\.format: {newer} \\(g2tr-real-items/1\\)"):
        load_items(tmp_path / "items.json")


def test_load_items_checks_each_item(tmp_path: Path) -> None:
    from models.recorded import RecordedError, load_items

    p = tmp_path / "items.json"
    good = {"id": "1", "video": "videos/1.mp4", "instruction": "Pick it", "box": [1, 2, 30, 40]}
    p.write_text(json.dumps({"format": "g2tr-real-items/1", "items": [good, {**good, "id": "2",
                                                                             "box": None}]}))
    assert [it["id"] for it in load_items(p)] == ["1", "2"]
    p.write_text(json.dumps({"format": "g2tr-real-items/1",
                             "items": [good, {**good, "box": [5, 5, 1, 1]}]}))
    with pytest.raises(RecordedError, match=r"items\.json: \$\.items\[1\]\.box: inverted"):
        load_items(p)
    p.write_text(json.dumps({"format": "g2tr-real-items/1", "items": [{**good, "video": ""}]}))
    with pytest.raises(RecordedError, match=r"\$\.items\[0\]\.video: expected a non-empty"):
        load_items(p)


def test_both_card_systems_share_the_rules() -> None:
    """A likelihood card and a noise card refuse the same bad probability with the same words."""
    from models.cards import CARD_DIR, NoiseCardError, load_card

    with pytest.raises(CardError, match=r"detector\.p_detect: expected a probability in "
                                        r"\[0, 1\], got 1\.2"):
        Cards.from_dict({"detector": {"p_detect": 1.2}})
    with pytest.raises(NoiseCardError, match=r"\$\.parameters\.p_jump\.value: expected a "
                                             r"probability in \[0, 1\], got 1\.2"):
        load_card(CARD_DIR / "sam2.json", overrides={"p_jump": 1.2})
