"""Boxes grown past the surface's outline by what changed there (models.opencv.extent)."""

import numpy as np

from models.opencv.extent import extend_past_surface
from models.opencv.objects import ObjectBlob


def blob(ident, box):
    return ObjectBlob(box=box, area=800, score=0.9, label="bottle", colors=("blue",),
                      appearance=np.full(51, 1 / 51), ident=ident)


def test_a_bottle_rising_past_the_far_edge_gets_its_cap_back():
    h, w = 120, 200
    table = np.zeros((h, w), bool)
    table[50:, :] = True
    change = np.zeros((h, w), np.float32)
    change[30:50, 24:38] = 2.0     # the cap, over the floor behind the table
    change[5:20, 150:190] = 2.0    # something far off (a person moving): not touching
    change[40:50, 60:200] = 2.0    # a wide strip behind the second object: not its part
    arms = [np.zeros((h, w), bool)] * 3
    bottle, cup = blob(0, (20.0, 50.0, 40.0, 90.0)), blob(1, (100.0, 50.0, 130.0, 80.0))
    frames = [[bottle, cup]] * 3
    out = extend_past_surface(frames, [change] * 3, arms, table)
    got = {o.ident: o.box for o in out[0]}
    assert got[0] == (20.0, 30.0, 40.0, 90.0)
    assert got[1] == (100.0, 50.0, 130.0, 80.0)
    assert all(f == out[0] for f in out)


def test_nothing_grows_where_the_box_side_lies_on_the_surface():
    h, w = 120, 200
    table = np.ones((h, w), bool)
    change = np.zeros((h, w), np.float32)
    change[30:50, 24:38] = 2.0
    frames = [[blob(0, (20.0, 50.0, 40.0, 90.0))]]
    out = extend_past_surface(frames, [change], [np.zeros((h, w), bool)], table)
    assert out[0][0].box == (20.0, 50.0, 40.0, 90.0)
