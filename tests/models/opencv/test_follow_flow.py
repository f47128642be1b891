"""DIS optical-flow following of a held object (models.opencv.stable._flow_follow)."""

import cv2
import numpy as np

from models.opencv.stable import _flow_follow


def _scene(rng, x, y, angle=0.0):
    bg = cv2.GaussianBlur(rng.integers(0, 255, (240, 320), dtype=np.uint8), (0, 0), 3)
    obj = cv2.GaussianBlur(np.random.default_rng(7).integers(0, 255, (50, 30), dtype=np.uint8),
                           (0, 0), 4)
    obj = cv2.normalize(obj, None, 0, 255, cv2.NORM_MINMAX)
    if angle:
        m = cv2.getRotationMatrix2D((15, 25), angle, 1.0)
        obj = cv2.warpAffine(obj, m, (30, 50), borderMode=cv2.BORDER_REFLECT)
    f = bg.copy()
    f[y:y + 50, x:x + 30] = obj
    return f


def test_flow_follows_a_moved_object():
    a = _scene(np.random.default_rng(1), 100, 80)
    b = _scene(np.random.default_rng(1), 112, 74)
    res = _flow_follow((100.0, 80.0, 130.0, 130.0), a, b, 40.0, 0.3)
    assert res is not None
    box, share = res
    assert abs(box[0] - 112) <= 2 and abs(box[1] - 74) <= 2
    assert abs((box[2] - box[0]) - 30) <= 3 and share >= 0.3


def test_flow_follows_a_slightly_tilted_object():
    a = _scene(np.random.default_rng(2), 100, 80)
    b = _scene(np.random.default_rng(2), 108, 84, angle=10.0)
    res = _flow_follow((100.0, 80.0, 130.0, 130.0), a, b, 40.0, 0.3)
    assert res is not None
    assert abs(res[0][0] - 108) <= 3 and abs(res[0][1] - 84) <= 3


def test_flow_loses_an_object_replaced_by_noise():
    rng = np.random.default_rng(3)
    a = _scene(rng, 100, 80)
    b = rng.integers(0, 255, a.shape, dtype=np.uint8)  # a different picture altogether
    assert _flow_follow((100.0, 80.0, 130.0, 130.0), a, b, 40.0, 0.5) is None
