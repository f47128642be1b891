"""Arm necks, far-edge strips, objects confirmed at the clip's end, a wood-coloured object
taken away: the stable-object rules added for the real clips, on synthetic masks and frames."""

from __future__ import annotations

import numpy as np

from models.opencv.hands import _cut_necks
from models.opencv.stable import _edge_strip, _table_top, stable_objects
from models.opencv.table import fit_wood, to_lab

H, W = 120, 160


def _arm_and_object() -> np.ndarray:
    fg = np.zeros((H, W), np.uint8)
    fg[0:60, 20:50] = 1  # an arm from the top border, 30 px wide
    fg[50:53, 50:70] = 1  # a 3 px strip (a shadow) to ...
    fg[40:80, 70:110] = 1  # ... a 40 x 40 object
    return fg


def test_still_object_on_a_neck_is_cut_from_the_arm() -> None:
    fg = _arm_and_object()
    out = _cut_necks(fg, np.zeros((H, W), bool), 9)
    assert out[45:75, 75:105].all()  # the object keeps its pixels
    assert out[10:50, 25:45].all()  # so does the arm
    import cv2
    n, lab = cv2.connectedComponents(out, connectivity=8)
    assert lab[20, 30] != lab[60, 90]  # but they are apart now
    assert n == 3


def test_live_piece_stays_joined() -> None:
    fg = _arm_and_object()
    live = np.zeros((H, W), bool)
    live[40:80, 70:110] = True  # skin-coloured: a hand, not an object
    out = _cut_necks(fg, live, 9)
    assert (out == fg).all()
    assert (_cut_necks(fg, np.zeros((H, W), bool), 0) == fg).all()


def test_edge_strip() -> None:
    table = np.zeros((H, W), bool)
    table[50:] = True
    top = _table_top(table)
    assert top[0] == 50 and top[-1] == 50
    assert _edge_strip((10.0, 52.0, 60.0, 60.0), top)  # 8 px tall, at the edge
    assert not _edge_strip((10.0, 52.0, 60.0, 80.0), top)  # 28 px tall: an object
    assert not _edge_strip((10.0, 70.0, 60.0, 78.0), top)  # flat but well inside the table


def _scene(n: int, obj_from: int | None, obj_to: int, colour: tuple[int, int, int],
           arm_near: bool) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray], np.ndarray,
                                    np.ndarray]:
    rng = np.random.default_rng(3)
    wood = np.array([120, 170, 215], np.float32)
    frames = np.empty((n, H, W, 3), np.uint8)
    arms = []
    for i in range(n):
        f = np.tile(wood, (H, W, 1)) + rng.normal(0, 1.5, (H, W, 3))
        if obj_from is not None and obj_from <= i < obj_to:
            f[50:80, 60:100] = colour
        frames[i] = np.clip(f, 0, 255).astype(np.uint8)
        a = np.zeros((H, W), bool)
        if arm_near:
            a[0:85, 106:118] = True  # an arm 6 px from the object, every frame
        arms.append(a)
    labs = [to_lab(f) for f in frames]
    table = np.ones((H, W), bool)
    chroma = fit_wood(labs[0]).chroma
    return frames, labs, arms, table, chroma


def test_object_by_an_arm_at_the_end_is_confirmed() -> None:
    frames, labs, arms, table, chroma = _scene(8, 4, 8, (200, 60, 40), arm_near=True)
    out = stable_objects(frames, labs, arms, table, chroma)
    # never promoted while the arm stays near, but at the end it was there, unchanged, since
    # frame 4: one identity over frames 4..7 with its box
    for i in range(4):
        assert out[i] == ()
    ids = {o.ident for i in range(4, 8) for o in out[i]}
    assert len(ids) == 1 and min(ids) >= 0
    assert out[7][0].box == (60.0, 50.0, 100.0, 80.0)


def test_wood_coloured_object_taken_away_is_gone() -> None:
    # a kraft-like object (the wood's chroma, darker; evidence 1.2 against the wood) taken away
    # at frame 5: gone after one frame of grace (frame 5 still reports it)
    frames, labs, arms, table, chroma = _scene(9, 0, 5, (40, 90, 130), arm_near=False)
    out = stable_objects(frames, labs, arms, table, chroma)
    assert len(out[0]) == 1 and out[0][0].ident == 0
    assert all(len(out[i]) == 1 for i in range(5))
    assert all(out[i] == () for i in range(6, 9))
