"""The belief weighs a parser's readings of an instruction (issue 18)."""

from dataclasses import replace
from pathlib import Path

import pytest

from g2tr_belief import Belief, Parse, read_log
from g2tr_belief.observations import ObservationLog, ParseReading, parse_log_lines
from g2tr_belief.query import Query, Reading

DATA = Path(__file__).resolve().parents[1] / "data"
TEXT = "Give me the thing I covered"


def _readings(a: float):
    base = Query(TEXT, verb="cover")
    return (Reading(replace(base, role="object"), a), Reading(replace(base, role="target"), 1 - a))


@pytest.fixture(scope="module")
def belief():
    return Belief.from_log(read_log(DATA / "cover_then_move.jsonl"))


def test_mixture_is_the_weighted_sum_of_the_readings(belief):
    (ro, pa), (rt, pb) = ((r.query, r.p) for r in _readings(0.7))
    po, pt = belief.posterior(ro), belief.posterior(rt)
    q = replace(ro, alternatives=_readings(0.7))
    mix = belief.posterior(q)
    for k in po.target_p:
        assert mix.target_p[k] == pytest.approx(pa * po.target_p[k] + pb * pt.target_p[k])
    assert [w for w, _ in mix.readings] == [pa, pb]
    assert mix.query is q


def test_the_cover_and_the_covered_share_a_box_so_both_readings_agree(belief):
    po = belief.posterior(_readings(1.0)[0].query)
    pt = belief.posterior(_readings(0.0)[1].query)
    # the cup was moved with the ball under it: the ball's answer is the cup's box
    assert po.candidates[0].box == pytest.approx(pt.candidates[0].box)
    mix = belief.posterior(replace(_readings(0.5)[0].query, alternatives=_readings(0.5)))
    assert mix.box == pytest.approx(po.box)
    assert mix.p == pytest.approx(0.5 * po.p + 0.5 * pt.p, abs=1e-9)


def test_parse_record_alternatives_are_used_for_the_instruction():
    log = read_log(DATA / "cover_then_move.jsonl")
    rec = Parse(source="parser", instruction=TEXT, temporal_question="", object_question="",
                action="", alternatives=(ParseReading(0.7, "cover", "object"),
                                         ParseReading(0.3, "cover", "target")))
    b = Belief.from_log(ObservationLog(video=log.video, records=log.records + (rec,)))
    via_record = b.posterior(Query(TEXT, verb="cover"))
    direct = Belief.from_log(log).posterior(replace(_readings(0.7)[0].query,
                                                    alternatives=_readings(0.7)))
    assert via_record.p == pytest.approx(direct.p, abs=1e-12)
    text = b.explain(Query(TEXT, verb="cover"))
    assert "Readings: cover/object class=None p=0.70" in text and "cover/target" in text


def test_parse_record_alternatives_round_trip_and_are_checked():
    rec = Parse(source="parser", instruction=TEXT, alternatives=(
        ParseReading(0.6, "cover", "target", "crock"), ParseReading(0.4, "stack", "target")))
    line = __import__("json").dumps(rec.to_dict())
    back = parse_log_lines(['{"kind": "video", "fps": 10, "size": [64, 48], "n_frames": 5}',
                            line]).records[0]
    assert back == rec and back.alternatives[0].object_class == "crock"
    bad = line.replace('"p": 0.4', '"p": 0.5')
    with pytest.raises(ValueError, match="alternatives.*sum to 1"):
        parse_log_lines(['{"kind": "video", "fps": 10, "size": [64, 48], "n_frames": 5}', bad])
