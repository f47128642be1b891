"""Grouping stable objects by common fate (models.opencv.grouping)."""

import numpy as np

from models.opencv.grouping import group_pieces, piece_groups
from models.opencv.objects import ObjectBlob


def blob(ident, box, area=100, occluded=False):
    return ObjectBlob(box=box, area=area, score=0.8, label="object", colors=("grey",),
                      appearance=np.full(51, 1 / 51), occluded=occluded, ident=ident)


def frames():
    cloth = blob(0, (0.0, 0.0, 40.0, 40.0), 1600)
    grip_l = blob(1, (100.0, 100.0, 120.0, 130.0), 600)
    body = blob(2, (121.0, 100.0, 160.0, 125.0), 900)  # 1 px from the left grip
    grip_r = blob(3, (160.0, 100.0, 180.0, 130.0), 600)
    later = blob(4, (181.0, 100.0, 200.0, 130.0), 500)  # touching, but put down 10 frames later
    out = [[cloth] for _ in range(3)]
    out += [[cloth, grip_l, body, grip_r] for _ in range(10)]
    out += [[cloth, grip_l, body, replace_occ(grip_r), later] for _ in range(3)]
    return out


def replace_occ(b):
    from dataclasses import replace
    return replace(b, occluded=True)


def test_pieces_that_appeared_together_touching_are_one_object():
    root = piece_groups(frames(), window=2, gap_px=2.0)
    assert root == {0: 0, 1: 1, 2: 1, 3: 1, 4: 4}
    out = group_pieces(frames(), window=2, gap_px=2.0)
    f = {o.ident: o for o in out[5]}
    assert sorted(f) == [0, 1]
    assert f[1].box == (100.0, 100.0, 180.0, 130.0) and f[1].area == 2100
    assert not f[1].occluded
    last = {o.ident: o for o in out[-1]}
    assert sorted(last) == [0, 1, 4]  # the later one stays its own object


def test_grouping_off_and_a_tight_gap_keep_pieces_apart():
    assert [len(f) for f in group_pieces(frames(), window=-1, gap_px=2.0)] == \
        [len(f) for f in frames()]
    root = piece_groups(frames(), window=2, gap_px=0.5)
    assert root[2] == 2 and root[3] == 2  # the body touches the right grip (gap 0) only
