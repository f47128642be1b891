"""Every kind of bad input the issue lists: the CLI prints one line naming the file, the line or JSON
path and the field, and exits 2, never with a traceback (CONTRACT.md §4).

Observation logs go through ``g2tr ground``, scene scripts through ``g2tr run SCENE``, noise cards
through ``g2tr ground --cards``, videos through ``g2tr ground --video`` and ``g2tr run VIDEO``.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import cv2
import numpy as np
import pytest

import scenes
from experiments.cli import main

DATA = Path(__file__).resolve().parents[1] / "data"
V = '{"kind": "video", "fps": 10, "size": [640, 480], "n_frames": 100}'


def det(frame: int = 1, boxes: str = "[[1, 2, 30, 40]]", scores: str = "[0.5]",
        labels: str = '["cup"]', extra: str = "") -> str:
    return (f'{{"kind": "detections", "source": "d", "frame": {frame}, "boxes": {boxes}, '
            f'"scores": {scores}, "labels": {labels}{extra}}}')


def run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_exit_2(code: int, out: str, err: str, pattern: str) -> None:
    assert code == 2, err
    assert out == ""
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert re.search(pattern, lines[0]), lines[0]


# ------------------------------------------------------------------------------ observation logs
LOGS: dict[str, tuple[str | bytes, str]] = {
    "truncated_line": (V + "\n" + det() + "\n" + det(2)[:40],
                       r"bad\.jsonl:3: not valid JSON .*truncated line"),
    "non_utf8": (V.encode() + b"\n" + det().encode()[:-2] + b'\xff"]}',
                 r"bad\.jsonl:2: not UTF-8 text \(byte \d+\)"),
    "nan": (V + "\n" + det(boxes="[[1, 2, NaN, 40]]"),
            r"bad\.jsonl:2: field 'boxes\[0\]': expected a finite number, got nan"),
    "infinity": (V + '\n{"kind": "event_time", "source": "c", "question": "q", '
                 '"seconds": Infinity}', r"bad\.jsonl:2: field 'seconds': expected a finite"),
    "nan_in_extra_key": (V + "\n" + det(extra=', "appearance": [[0.5, NaN]]'),
                         r"bad\.jsonl:2: field 'appearance\[0\]\[1\]': expected finite numbers"),
    "inverted_box": (V + "\n" + det(boxes="[[30, 2, 1, 40]]"),
                     r"bad\.jsonl:2: field 'boxes\[0\]': inverted or zero-area box"),
    "zero_area_box": (V + "\n" + det(boxes="[[1, 2, 1, 40]]"),
                      r"bad\.jsonl:2: field 'boxes\[0\]': inverted or zero-area box"),
    "frame_past_video": (V + "\n" + det(frame=100),
                         r"bad\.jsonl:2: field 'frame': frame 100 is past the video \(100"),
    "track_past_video": (V + '\n{"kind": "track", "source": "s", "start_frame": 95, '
                         '"boxes": ' + json.dumps([[1, 2, 30, 40]] * 6) + "}",
                         r"bad\.jsonl:2: field 'boxes': run of 6 frames from 95 goes past"),
    "seconds_past_video": (V + '\n{"kind": "event_time", "source": "c", "question": "q", '
                           '"seconds": 10.5}', r"bad\.jsonl:2: field 'seconds': 10\.5 s is past"),
    "duplicated_record": (V + "\n" + det(3) + "\n" + det(4) + "\n" + det(3),
                          r"bad\.jsonl:4: field 'kind': duplicate of line 2"),
    "duplicated_frame": (V + "\n" + det(3) + "\n" + det(3, boxes="[[5, 5, 50, 50]]"),
                         r"bad\.jsonl:3: field 'frame': frame 3 of source 'd' already reported "
                         r"at line 2 \(duplicated frame\)"),
    "unknown_kind": (V + '\n{"kind": "gaze", "source": "x"}',
                     r"bad\.jsonl:2: field 'kind': unknown kind 'gaze'"),
    "record_before_video_line": (det() + "\n" + V,
                                 r"bad\.jsonl:1: field 'kind': the first line must be a 'video'"),
    "second_video_line": (V + "\n" + det() + "\n" + V,
                          r"bad\.jsonl:3: field 'kind': a second 'video' line"),
    "unequal_lists": (V + "\n" + det(scores="[0.5, 0.6]"),
                      r"bad\.jsonl:2: field 'scores': expected 1 entries \(one per box\), got 2"),
    "unequal_labels": (V + "\n" + det(labels='["cup", "cup"]'),
                       r"bad\.jsonl:2: field 'labels': expected 1 entries"),
    "chosen_out_of_range": (V + '\n{"kind": "choice", "source": "v", "frame": 3, "question": "q",'
                            ' "options": [[1, 2, 3, 4]], "chosen": 1}',
                            r"bad\.jsonl:2: field 'chosen': index 1 out of range for 1 options"),
    "chosen_negative": (V + '\n{"kind": "choice", "source": "v", "frame": 3, "question": "q", '
                        '"options": [[1, 2, 3, 4]], "chosen": -1}',
                        r"bad\.jsonl:2: field 'chosen': index -1 out of range"),
    "negative_size": ('{"kind": "video", "fps": 10, "size": [-640, 480], "n_frames": 100}',
                      r"bad\.jsonl:1: field 'size': expected a number > 0, got -640"),
    "negative_frame": (V + "\n" + det(frame=-1),
                       r"bad\.jsonl:2: field 'frame': expected a number >= 0, got -1"),
    "future_format": ('{"kind": "video", "format": "g2tr-log/2", "fps": 10, "size": [640, 480], '
                      '"n_frames": 100}',
                      r"bad\.jsonl:1: field 'format': version 2 is newer than this reader"),
    "missing_key": (V + '\n{"kind": "class", "source": "v", "question": "q"}',
                    r"bad\.jsonl:2: field 'label': missing required key"),
    "wrong_type": (V + "\n" + det(frame='"three"'),
                   r"bad\.jsonl:2: field 'frame': expected a number, got str"),
    "huge_integer": (V + "\n" + det(frame="1" + "0" * 30),
                     r"bad\.jsonl:2: field 'frame': expected a number of magnitude at most"),
    "too_deep": (V + "\n" + "[" * 100_000 + "]" * 100_000,
                 r"bad\.jsonl:2: not valid JSON: nested too deeply"),
    "not_an_object": (V + "\n[1, 2, 3]", r"bad\.jsonl:2: expected a JSON object, got list"),
    "empty_file": ("", r"bad\.jsonl: empty log: expected a 'video' line first"),
    "blank_lines_only": ("\n\n  \n", r"bad\.jsonl: empty log"),
}


@pytest.mark.parametrize("case", sorted(LOGS))
def test_bad_log_exits_2_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                       case: str) -> None:
    content, pattern = LOGS[case]
    p = tmp_path / "bad.jsonl"
    p.write_bytes(content if isinstance(content, bytes) else content.encode())
    assert_one_line_exit_2(*run(capsys, "ground", str(p), "--instruction", "give me the cup",
                                "--json"), pattern)


def test_a_log_in_any_order_is_not_out_of_order(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    """Records may come in any order (CONTRACT.md §3): frames reversed answer as in file order."""
    lines = (DATA / "visible_pick.jsonl").read_text().splitlines()
    p = tmp_path / "reversed.jsonl"
    p.write_text("\n".join([lines[0], *reversed(lines[1:])]) + "\n")
    code, out, err = run(capsys, "ground", str(p), "--instruction", "Give me the cup I moved",
                         "--json")
    assert code == 0, err
    assert [round(x) for x in json.loads(out)["box"]] == [270, 270, 330, 330]


# ------------------------------------------------------------------------------ scene scripts
def _demo() -> dict:
    return json.loads(scenes.library_path().read_text())


def _scene(mutate) -> str:  # type: ignore[no-untyped-def]
    d = _demo()
    mutate(d)
    return json.dumps(d)


SCENES: dict[str, tuple[str | bytes, str]] = {
    "truncated": (json.dumps(_demo())[:300], r"x\.scene\.json: \$: not JSON: .* at line 1"),
    "non_utf8": (json.dumps(_demo()).encode().replace(b"green", b"gr\xe9en", 1),
                 r"x\.scene\.json: \$: not UTF-8 text \(byte \d+\)"),
    "empty": ("", r"x\.scene\.json: \$: empty file"),
    "nan": (_scene(lambda d: d["objects"][0].__setitem__("at", [float("nan"), 330])),
            r"x\.scene\.json: objects\[0\]\.at\[0\]: expected a finite number, got nan"),
    "infinite_fps": (_scene(lambda d: d.__setitem__("fps", float("inf"))),
                     r"x\.scene\.json: fps: expected a finite number, got inf"),
    "unknown_verb": (_scene(lambda d: d["actions"][0].__setitem__("verb", "juggle")),
                     r"x\.scene\.json: actions\[0\]\.verb: unknown verb 'juggle'"),
    "id_not_defined": (_scene(lambda d: d["actions"][1].__setitem__("target", "spoon")),
                       r"x\.scene\.json: actions\[1\]\.target: unknown object id 'spoon'"),
    "query_answer_not_defined": (_scene(lambda d: d["queries"][0].__setitem__("answer", "fork")),
                                 r"x\.scene\.json: queries\[0\]\.answer: unknown object id"),
    "overlapping_actions": (_scene(lambda d: d["actions"][1].__setitem__("start", 3.0)),
                            r"x\.scene\.json: actions\[1\]\.start: overlaps actions\[0\]"),
    "negative_size": (_scene(lambda d: d["objects"][2].__setitem__("size", [-70, 70])),
                      r"x\.scene\.json: objects\[2\]\.size: sizes must be positive"),
    "future_version": (_scene(lambda d: d.__setitem__("format", "g2tr-scene/2")),
                       r"x\.scene\.json: format: version 2 is newer than this reader"),
    "duplicate_object_id": (_scene(lambda d: d["objects"][1].__setitem__("id", "cloth_a")),
                            r"x\.scene\.json: objects\[1\]\.id: duplicate id 'cloth_a'"),
    "end_before_start": (_scene(lambda d: d["actions"][0].__setitem__("end", 0.5)),
                         r"x\.scene\.json: actions\[0\]\.end: end 0\.5 s must be after start"),
    "not_an_object": ("[1, 2]", r"x\.scene\.json: \$: a scene script is a JSON object"),
}


@pytest.mark.parametrize("case", sorted(SCENES))
def test_bad_scene_exits_2_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                         case: str) -> None:
    content, pattern = SCENES[case]
    p = tmp_path / "x.scene.json"
    p.write_bytes(content if isinstance(content, bytes) else content.encode())
    assert_one_line_exit_2(*run(capsys, "run", str(p), "--query", "0", "--out",
                                str(tmp_path / "out"), "--json"), pattern)
    assert not (tmp_path / "out" / "video.mp4").exists()  # refused before rendering


# ------------------------------------------------------------------------------ noise cards
CARDS: dict[str, tuple[str | bytes, str]] = {
    "unknown_parameter": ('{"choice": {"acuracy": 0.8}}',
                          r"c\.json: choice\.acuracy: unknown parameter"),
    "probability_above_one": ('{"choice": {"accuracy": 1.5}}',
                              r"c\.json: choice\.accuracy: expected a probability in \[0, 1\]"),
    "negative": ('{"event_time": {"sigma_s": -1}}',
                 r"c\.json: event_time\.sigma_s: expected a non-negative number"),
    "nan": ('{"event_time": {"sigma_s": NaN}}',
            r"c\.json: event_time\.sigma_s: expected a finite number, got nan"),
    "fractional_count": ('{"class": {"n_alternatives": 2.5}}',
                         r"c\.json: class\.n_alternatives: expected a whole number >= 1"),
    "future_format": ('{"format": "g2tr-cards/3"}',
                      r"c\.json: format: version 3 is newer than this reader"),
    "unknown_section": ('{"gaze": {}}', r"c\.json: gaze: unknown section"),
    "unknown_source_section": ('{"sources": {"x": {"gaze": {}}}}',
                               r"c\.json: sources\.x\.gaze: unknown section"),
    "truncated": ('{"choice": {"accur', r"c\.json: not valid JSON"),
    "non_utf8": (b'{"choice": {"accuracy": 0.8}, "note": "\xff"}', r"c\.json: not UTF-8 text"),
    "empty": ("", r"c\.json: empty file"),
}


@pytest.mark.parametrize("case", sorted(CARDS))
def test_bad_card_exits_2_with_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                        case: str) -> None:
    content, pattern = CARDS[case]
    p = tmp_path / "c.json"
    p.write_bytes(content if isinstance(content, bytes) else content.encode())
    assert_one_line_exit_2(*run(capsys, "ground", str(DATA / "visible_pick.jsonl"),
                                "--instruction", "Give me the cup I moved", "--cards", str(p),
                                "--json"), pattern)


def test_models_noise_card_of_a_newer_format_is_refused(tmp_path: Path) -> None:
    from models.cards import CARD_DIR, NoiseCardError, load_card

    d = json.loads((CARD_DIR / "sam2.json").read_text())
    d["format"] = "g2tr-noise-card/2"
    p = tmp_path / "sam2.json"
    p.write_text(json.dumps(d))
    with pytest.raises(NoiseCardError, match=r"sam2\.json: \$\.format: version 2 is newer"):
        load_card(p)
    p.write_bytes(b"\xff\xfe")
    with pytest.raises(NoiseCardError, match=r"sam2\.json: not UTF-8 text"):
        load_card(p)


# ------------------------------------------------------------------------------ videos
def _write_video(path: Path, n: int, size: tuple[int, int] = (640, 480),
                 fourcc: str = "MJPG") -> None:
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 10, size)
    rng = np.random.default_rng(7)
    for _ in range(n):
        w.write(rng.integers(0, 255, (size[1], size[0], 3), dtype=np.uint8))
    w.release()


@pytest.fixture(scope="module")
def videos(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("videos")
    good = d / "good.avi"
    _write_video(good, 100)
    data = good.read_bytes()
    trunc = d / "truncated.avi"
    trunc.write_bytes(data[: len(data) * 6 // 10])
    short = d / "short.avi"
    _write_video(short, 40)
    small = d / "small.avi"
    _write_video(small, 100, size=(320, 240))
    mp4 = d / "cut.mp4"
    _write_video(d / "full.mp4", 30, fourcc="mp4v")
    mp4.write_bytes((d / "full.mp4").read_bytes()[:2000])
    junk = d / "junk.mp4"
    junk.write_bytes(b"this is not a video\n" * 50)
    empty = d / "empty.mp4"
    empty.write_bytes(b"")
    return {"good": good, "truncated": trunc, "short": short, "small": small, "cut_mp4": mp4,
            "junk": junk, "empty": empty, "missing": d / "missing.avi"}


VIDEO_CASES = {
    "missing": r"missing\.avi: no such video file",
    "junk": r"junk\.mp4: cannot open as a video",
    "empty": r"empty\.mp4: cannot open as a video",
    "cut_mp4": r"cut\.mp4: cannot open as a video",
    "truncated": r"truncated\.avi: truncated: frame 99 \(the log's last\) cannot be decoded",
    "short": r"short\.avi: has 40 frames, the observation log says 100",
    "small": r"small\.avi: frames are 320x240 px, the observation log says 640x480",
}


@pytest.mark.parametrize("case", sorted(VIDEO_CASES))
def test_bad_video_for_ground_exits_2(videos: dict[str, Path], capsys: pytest.CaptureFixture[str],
                                      case: str) -> None:
    assert_one_line_exit_2(*run(capsys, "ground", str(DATA / "visible_pick.jsonl"),
                                "--instruction", "Give me the cup I moved", "--video",
                                str(videos[case]), "--json"), VIDEO_CASES[case])


def test_the_log_s_own_video_is_accepted(videos: dict[str, Path]) -> None:
    from g2tr_belief.appearance import FrameReader

    r = FrameReader(videos["good"])
    r.check(100, (640, 480))
    assert r.frame(0) is not None and r.frame(99) is not None  # rewound after the check
    r.close()


@pytest.mark.parametrize("case,pattern", [
    ("truncated", r"truncated\.avi: truncated: decoded \d+ of 100 declared frames"),
    ("junk", r"junk\.mp4: cannot be opened as a video"),
    ("empty", r"empty\.mp4: cannot be opened as a video"),
])
def test_bad_recorded_video_for_run_exits_2(videos: dict[str, Path],
                                            capsys: pytest.CaptureFixture[str], case: str,
                                            pattern: str) -> None:
    assert_one_line_exit_2(*run(capsys, "run", str(videos[case]), "--instruction",
                                "give me the cup", "--json"), pattern)


# ------------------------------------------------------------------------------ arguments
ARGS = {
    "negative_frames": (["bench", "--frames", "-3"],
                        r"^g2tr bench: error: argument --frames: expected a whole number >= 1"),
    "zero_objects": (["bench", "--objects", "0"], r"argument --objects: expected a whole number"),
    "word_for_number": (["bench", "--frames", "many"], r"expected a whole number, got 'many'"),
    "negative_seed": (["observe", "x", "--models", "oracle", "--query", "0", "--seed", "-1"],
                      r"argument --seed: expected a whole number >= 0, got -1"),
    "negative_query": (["run", "x.scene.json", "--query", "-2"],
                       r"argument --query: expected a whole number >= 0, got -2"),
    "zero_pairs": (["experiment", "table1", "--pairs", "0"], r"argument --pairs: expected"),
    "unknown_command": (["juggle"], r"^g2tr: error: argument command: invalid choice"),
    "unknown_models": (["observe", "x", "--models", "gpt9", "--query", "0"],
                       r"argument --models: invalid choice: 'gpt9'"),
    "missing_instruction": (["ground", "log.jsonl"],
                            r"the following arguments are required: --instruction"),
    "missing_log": (["ground", "nope.jsonl", "--instruction", "x"],
                    r"nope\.jsonl: cannot read: No such file"),
    "unknown_method": (["ground", str(DATA / "visible_pick.jsonl"), "--instruction", "x",
                        "--method", "oracle9"], r"unknown method 'oracle9'"),
    "video_needs_instruction": (["run", "VIDEO"], r"a video needs --instruction TEXT"),
    "missing_run_input": (["run", "nothing.scene.json", "--query", "0"],
                          r"nothing\.scene\.json: no such file"),
}


@pytest.mark.parametrize("case", sorted(ARGS))
def test_bad_arguments_exit_2_with_one_line(videos: dict[str, Path],
                                            capsys: pytest.CaptureFixture[str],
                                            case: str) -> None:
    argv, pattern = ARGS[case]
    argv = [str(videos["good"]) if a == "VIDEO" else a for a in argv]
    try:
        code = main(argv)
    except SystemExit as e:  # argparse exits itself
        code = int(e.code or 0)
    out, err = capsys.readouterr()
    assert_one_line_exit_2(code, out, err, pattern)


def test_query_index_past_the_scene_s_queries(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    p = tmp_path / "demo.scene.json"
    p.write_text(json.dumps(_demo()))
    import scenes.script as ss

    n = len(ss.load_script(p).queries)
    # the scene renders first (valid), then the index is refused
    assert_one_line_exit_2(*run(capsys, "run", str(p), "--query", str(n), "--out",
                                str(tmp_path / "out")), rf"--query {n} out of range \({n} queries")
