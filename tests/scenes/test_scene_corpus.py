"""The corpus generator: the paper's proportions, distinct and valid scenes, tags from the
world."""

from __future__ import annotations

import json
from collections import Counter
from typing import Any

import numpy as np
import pytest

from scenes import load_script, simulate
from scenes.corpus import PAPER_COUNTS, generate, main, query_tags


@pytest.fixture(scope="module")
def paper() -> list[dict[str, Any]]:
    return generate(155, np.random.default_rng(7), like_paper=True)


def test_like_paper_proportions_exact(paper: list[dict[str, Any]]) -> None:
    assert len(paper) == 155 and all(len(s["queries"]) == 1 for s in paper)
    c = Counter(t for s in paper for t in s["queries"][0]["tags"])
    for (a, b), (na, nb) in PAPER_COUNTS.items():
        assert (c[a], c[b]) == (na, nb)
    assert (c["SH"], c["MH"], c["SS"], c["SC"], c["SI"], c["MI"], c["PO"], c["CO"]) == \
        (56, 99, 98, 57, 62, 93, 36, 119)


def test_scenes_distinct_valid_and_in_range(paper: list[dict[str, Any]]) -> None:
    sigs = {json.dumps([s["objects"], s["actions"]], sort_keys=True) for s in paper}
    assert len(sigs) == 155
    classes, colours = set(), set()
    for s in paper[:40]:
        sc = load_script(s)
        assert 6.0 <= sc.duration <= 30.0 and 3 <= len(sc.objects) <= 6
        classes |= {o.cls for o in sc.objects}
        colours |= {o.color for o in sc.objects}
    assert len(classes) >= 12 and len(colours) >= 8
    assert len({s["queries"][0]["instruction"] for s in paper}) >= 150


def test_tags_recomputed_from_the_world(paper: list[dict[str, Any]]) -> None:
    for s in paper[::10]:
        w = simulate(load_script(s))
        q = s["queries"][0]
        hops = 2 if "MH" in q["tags"] else 1
        assert query_tags(w, q["answer"], hops) == q["tags"]
        assert ("MI" in q["tags"]) == (len(s["actions"]) > 1)


def test_seeded_and_cli(tmp_path: Any, capsys: Any) -> None:
    a = generate(4, np.random.default_rng(3))
    b = generate(4, np.random.default_rng(3))
    assert a == b
    assert main(["--pairs", "3", "--out", str(tmp_path), "--seed", "1"]) == 0
    files = sorted(tmp_path.glob("*.scene.json"))
    assert len(files) == 3 and all(load_script(p) for p in files)
    out = json.loads(capsys.readouterr().out)
    assert out["scenes"] == 3
