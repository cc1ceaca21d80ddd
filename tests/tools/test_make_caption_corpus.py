"""tools/make_caption_corpus.py: window files, captions that match their window, paraphrases
that keep the facts, determinism, resume and the train / held-out seed split."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))

import make_caption_corpus as C  # noqa: E402

from hsi.synth import paraphrase as P  # noqa: E402
from msq.motion import Motion  # noqa: E402

CFG = C.CorpusConfig()
SEEDS = range(0, 12)


@pytest.fixture(scope="module")
def windows() -> list[Motion]:
    return [w for s in SEEDS for w in C.seed_windows(s, CFG)]


def _run(out: Path, seeds: str, *extra: str) -> None:
    assert C.main(["--out", str(out), "--seeds", seeds, "--quiet", *extra]) == 0


def test_files_keys_shapes_and_lengths(tmp_path):
    _run(tmp_path, "0:3")
    files = sorted(tmp_path.glob("seed_*.npz"))
    assert len(files) == 9  # three windows for each of three seeds
    for p in files:
        with np.load(p, allow_pickle=False) as d:
            assert set(d.files) == {"joints", "fps", "text", "meta"}
            j = d["joints"]
            assert j.dtype == np.float32 and j.shape[1:] == (22, 3)
            assert float(d["fps"]) == 30.0
            lines = str(d["text"]).split("\n")
        n20 = Motion(j, 30.0).resample(20.0).num_frames
        assert 40 <= n20 <= 196, (p.name, n20)
        assert 2 <= len(lines) <= 3 and all(x.strip() for x in lines)
        assert lines[0].startswith("a person ") and len(set(lines)) == len(lines)
    summary = (tmp_path / "summary.json").read_text()
    assert '"samples": 9' in summary and '"synthetic": 9' in summary


def test_caption_first_line_is_describe_motion_of_the_window(windows):
    """The canonical caption is `describe_motion` of the window's own frames and segments."""
    from hsi.synth.language import describe_motion
    from hsi.synth.segments import Segment

    for w in windows:
        segs = [Segment(a, s, e, tuple(h) if h else None, t) for a, s, e, t, h
                in w.meta["segments"]]
        assert segs[0].start == 0 and segs[-1].stop == w.num_frames
        assert all(x.stop == y.start for x, y in zip(segs[:-1], segs[1:], strict=True))
        assert w.text.split("\n")[0] == describe_motion(w, segs)


def _pelvis(w: Motion) -> tuple[float, float]:
    """(height range, horizontal path length) of the pelvis in the window."""
    p = w.joints[:, 0].astype(np.float64)
    return float(np.ptp(p[:, 2])), float(np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1).sum())


def test_captions_describe_what_the_window_shows(windows):
    """Measured on the joints, not on the tool's own segments: a window whose pelvis drops
    0.25 m or more sits or lies; one that travels over 1 m at a constant pelvis height walks
    and neither sits nor lies."""
    sat = walked = 0
    for w in windows:
        first = w.text.split("\n")[0]
        drop, path = _pelvis(w)
        if drop > 0.25:
            assert "sit" in first or "lie" in first, (w.meta, first)
            sat += 1
        elif drop < 0.08 and path > 1.0:
            assert "walks" in first and "sit" not in first and "lie" not in first, first
            walked += 1
    assert sat >= 3 and walked >= 3  # both kinds occur in these seeds


def test_sit_window_names_the_chair_and_lie_window_the_bed(windows):
    texts = [w.text.split("\n")[0] for w in windows]
    for w, t in zip(windows, texts, strict=True):
        actions = [s[0] for s in w.meta["segments"]]
        if "sit" in actions:
            assert "chair" in t
        if "lie" in actions:
            assert "bed" in t


def _check_paraphrase_facts(windows: list[Motion]) -> None:
    from hsi.synth.action_words import NUMBER, NUMBERS

    numbers = set(NUMBERS) | {w.split()[0] for w in NUMBER}
    for w in windows:
        canon, *paras = w.text.split("\n")
        assert paras
        for p in paras:
            assert p != canon
            for fact in ("chair", "bed", "floor"):
                assert (fact in canon) == (fact in p), (canon, p)
            assert ([x for x in canon.split() if x.strip(".,") in numbers]
                    == [x for x in p.split() if x.strip(".,") in numbers]), (canon, p)
            if "turns around" in canon:
                assert any(x in p for x in ("turns around", "turns back", "turns round",
                                            "the other way", "turning around", "turning back",
                                            "turning round"))
            for side in ("left", "right"):
                assert (side in canon) == (side in p), (canon, p)


def test_paraphrases_keep_the_facts(windows):
    _check_paraphrase_facts(windows)


def test_reword_examples():
    rng = np.random.default_rng(0)
    out = {P.reword("slowly walks four steps forward and turns left", rng) for _ in range(30)}
    assert len(out) > 5
    assert all("four step" in o and "left" in o for o in out)
    assert all(any(x in o for x in ("slow", "leisurely")) for o in out)
    assert P.split_clauses("a person walks two steps forward and turns left, sits down on a "
                           "chair and stands up.")[1] == [
        "walks two steps forward and turns left", "sits down on a chair", "stands up"]


def test_same_seed_same_bytes_and_resume(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    _run(a, "5:7")
    _run(b, "5:7")
    names = sorted(p.name for p in a.glob("*.npz"))
    assert names == sorted(p.name for p in b.glob("*.npz")) and names
    for n in names:
        assert (a / n).read_bytes() == (b / n).read_bytes(), n
    # resume: an existing seed is skipped (its marker file is left alone) ...
    marker = a / "seed_000005_w0.npz"
    Motion(np.zeros((3, 22, 3)), 30.0, "sentinel").save(marker)
    sentinel = marker.read_bytes()
    _run(a, "5:7")
    assert marker.read_bytes() == sentinel
    # ... and a removed seed is written again, identically
    original = (b / "seed_000006_w0.npz").read_bytes()
    for p in a.glob("seed_000006_*.npz"):
        p.unlink()
    _run(a, "5:8")
    assert (a / "seed_000006_w0.npz").read_bytes() == original
    assert (a / "seed_000007_w0.npz").is_file()


def test_train_and_heldout_seeds_are_disjoint(tmp_path):
    with pytest.raises(SystemExit):
        C.main(["--out", str(tmp_path), "--seeds", "99999:100001", "--quiet"])
    _run(tmp_path / "train", "0:2")
    _run(tmp_path / "held", f"{C.HELDOUT_START}:{C.HELDOUT_START + 2}")
    train = {Motion.load(p).meta["seed"] for p in (tmp_path / "train").glob("*.npz")}
    held = {Motion.load(p).meta["seed"] for p in (tmp_path / "held").glob("*.npz")}
    assert train == {0, 1} and held == {C.HELDOUT_START, C.HELDOUT_START + 1}
    a = Motion.load(tmp_path / "train" / "seed_000000_w0.npz").joints
    b = Motion.load(tmp_path / "held" / f"seed_{C.HELDOUT_START:06d}_w0.npz").joints
    assert a.shape != b.shape or not np.allclose(a, b)


def test_cmu_absent_is_skipped_with_reason(tmp_path):
    n, reason = C.write_cmu(tmp_path, tmp_path / "no_such_cmu", CFG)
    assert n == 0 and "absent" in reason and "no_such_cmu" in reason


def test_cmu_windows(tmp_path, cmu_dir):
    from msq.train.data import load_cmu

    (take,) = load_cmu(cmu_dir, ["74_12"])
    wins = C.cmu_windows(take, "74_12", C.load_take_captions(cmu_dir), CFG)
    assert wins and all(w.fps == 30.0 for w in wins)
    for w in wins:  # seated throughout: the caption sits and never walks
        first = w.text.split("\n")[0]
        assert "sits" in first and "walk" not in first, first
        assert 2.0 <= w.duration <= min(CFG.max_s, take.duration) + 1e-6
    (hops,) = load_cmu(cmu_dir, ["01_01"])
    wins = C.cmu_windows(hops, "01_01", C.load_take_captions(cmu_dir), CFG)
    assert any("hops" in w.text.split("\n")[0] for w in wins)
    assert all("hops forward with both feet" in w.meta["take_captions"][0] for w in wins)


def test_everyday_mix_writes_day_windows_whose_captions_name_their_moves(tmp_path):
    """`--mix everyday`: `day_*` files; a window holding one move of a standing body is
    captioned with that move's clause (measured), and the classic files are untouched."""
    _run(tmp_path, "0:12", "--mix", "everyday")
    files = sorted(tmp_path.glob("day_*.npz"))
    assert len(files) >= 30 and not list(tmp_path.glob("seed_*.npz"))
    words = {"wave": "waves", "raise": ("raises", "reaches up"), "point": "points",
             "clap": "claps", "punch": ("punch",), "squat": "squats", "pick up": "picks",
             "jump": "jumps", "sidestep": "sideways", "turn": "in place"}
    seen = set()
    for p in files:
        w = Motion.load(p)
        assert w.meta["programme"] == "everyday"
        moves = {s[0] for s in w.meta["segments"]} & set(words)
        caption = w.text.split("\n")[0]
        for move in moves:
            want = words[move] if isinstance(words[move], tuple) else (words[move],)
            assert any(x in caption for x in want), (p.name, move, caption)
        seen |= moves
    assert len(seen) >= 5  # twelve seeds already reach most of the moves
    _check_paraphrase_facts([Motion.load(p) for p in files])
    summary = (tmp_path / "summary.json").read_text()
    assert f'"synthetic": {len(files)}' in summary


def test_active_mix_cuts_runs_only_at_their_pace_and_names_the_pace(tmp_path):
    """`--mix active`: `act_*` files; a window edge inside a run lies where the body runs at
    its pace, never in its start or stop, and a run is worded by its measured pace."""
    from hsi.synth.action_words import FAST_MPS, JOG_MPS, RUN_HOLD_S
    from hsi.synth.everyday import ACTIVE_MIX, everyday_programme

    _run(tmp_path, "2000:2016", "--mix", "active")
    files = sorted(tmp_path.glob("act_*.npz"))
    assert files and not list(tmp_path.glob("day_*.npz"))
    runs = 0
    for p in files:
        w = Motion.load(p)
        full = everyday_programme(w.meta["seed"], w.fps, ACTIVE_MIX)
        ok = C.edge_mask(full, CFG)
        assert ok[w.meta["start"]] and ok[w.meta["stop"] - 1]
        for seg in full.meta["segments"]:
            if seg["action"] != "run":
                continue
            a, b = seg["start"] + seg["steady"][0], seg["start"] + seg["steady"][1]
            for edge in (w.meta["start"], w.meta["stop"] - 1):
                # (a phase's last frame is the next one's first: `phase_spans`)
                assert not (seg["start"] < edge < a or b <= edge < seg["stop"] - 1), p.name
        caption = w.text.split("\n")[0]
        for action, lo, hi, *_ in w.meta["segments"]:
            if action != "run":
                continue
            runs += 1
            xy = w.joints[lo:hi, 0, :2].astype(np.float64)
            n = int(round(RUN_HOLD_S * w.fps))
            pace = (np.linalg.norm(xy[n:] - xy[:-n], axis=-1) * w.fps / n).max()
            word = ("jogs" if pace < JOG_MPS else
                    "runs forward quickly" if pace >= FAST_MPS else "runs forward")
            assert word in caption, (p.name, pace, caption)
            if word == "runs forward" and caption.count("run") == 1:
                assert "quickly" not in caption, (p.name, pace, caption)
    assert runs >= 5


def test_real_phrasing_paraphrases_keep_the_facts_with_real_subjects_and_tense(tmp_path):
    """`--phrasing real`: the canonical line is the engine's, the paraphrases keep its numbers,
    sides and furniture, start with a subject people write, and some are in the progressive."""
    from dataclasses import replace

    from hsi.synth.real_phrasing import SUBJECTS, kitml_path

    if not kitml_path().is_file():
        pytest.skip("../shared/data/text is absent: the real descriptions are needed")
    cfg = replace(CFG, phrasing="real")
    wins = [w for s in range(0, 10) for w in C.seed_windows(s, cfg, "everyday")]
    plain = [w for s in range(0, 10) for w in C.seed_windows(s, CFG, "everyday")]
    assert [w.text.split("\n")[0] for w in wins] == [w.text.split("\n")[0] for w in plain]
    paras = [p for w in wins for p in w.text.split("\n")[1:]]
    assert paras and all(any(p.startswith(s + " ") for s in SUBJECTS) for p in paras)
    assert any(re.match(r"\w+( \w+)? is \w+ing\b", p) for p in paras)
    _check_paraphrase_facts(wins)
    _run(tmp_path, "0:2", "--mix", "everyday", "--phrasing", "real")
    assert len(list(tmp_path.glob("day_*.npz"))) == 6


def test_broad_mix_adds_free_poses_named_in_the_captions(tmp_path):
    """`--mix broad` (brd_* files): the active mix with free poses; the windows that hold one
    say "moves both arms around" (seeds 8 and 11 draw one), and the paraphrases keep it."""
    wins = [w for s in (8, 11) for w in C.seed_windows(s, CFG, "broad")]
    free = [w for w in wins if "moves both arms around" in w.text.split("\n")[0]]
    assert len(free) >= 2
    for w in free:
        assert any(seg[0] == "free pose" for seg in w.meta["segments"])
        assert all("arms" in p for p in w.text.split("\n")[1:])
    _check_paraphrase_facts(free)
    _run(tmp_path, "8:9", "--mix", "broad")
    assert len(list(tmp_path.glob("brd_*.npz"))) == 3
