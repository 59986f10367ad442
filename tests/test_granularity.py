"""What each granularity carries (m3g_lite.granularity): input dependence, freezing, coarse-to-fine, gesture levels."""
import json
import math

import numpy as np
import pytest
import torch

from m3g_lite.errors import DataError
from m3g_lite.granularity import (COLUMNS, cumulative_decoding, freeze_effect, freeze_series, input_dependence, level_masks,
                                  part_input_dependence, series_usage)
from m3g_lite.granularity_report import carry_table, format_carry_table, format_cumulative, format_freeze_effect
from m3g_lite.metrics import jrmse
from m3g_lite.motion import Motion, part_features
from m3g_lite.part_tokenizers import PartTokenizers, part_config
from m3g_lite.tokenizer import MGVQVAE

TINY = dict(hidden=8, latent_dim=8, codebook_size=16, n_res=1)


pytestmark = pytest.mark.usefixtures("one_thread")  # tests/conftest.py


def wavy_motion(T: int, seed: int = 0) -> Motion:
    """A clip of T frames where every joint, expression and the root move (a few sinusoids)."""
    rng = np.random.default_rng(seed)
    t = np.arange(T)[:, None] / 30.0
    poses = 0.4 * np.sin(2 * np.pi * rng.uniform(0.5, 3.0, (1, 165)) * t + rng.uniform(0, 6, (1, 165)))
    expr = 0.3 * np.sin(2 * np.pi * rng.uniform(0.5, 3.0, (1, 100)) * t + rng.uniform(0, 6, (1, 100)))
    trans = np.concatenate([0.3 * t, 0.02 * np.sin(5 * t), -0.2 * t + 0.05 * np.sin(3 * t)], axis=1)
    return Motion(poses, expr, trans + rng.uniform(-2, 2, 3))  # away from the origin: decoding must start there


def bundle(parts=("upper", "lower"), seed=0, motions=()) -> PartTokenizers:
    torch.manual_seed(seed)
    # Unscaled convs: an untrained model's coarse latents then still depend on the input.
    tok = PartTokenizers(lambda p: part_config(p, scaled=False, **TINY), parts=parts)
    if motions:
        tok.fit_stats([m.to_features() for m in motions])
    return tok.eval()


def bias_only(model: MGVQVAE, i: int) -> None:
    """Encoder i outputs its last conv's bias whatever the input: series i becomes one constant token."""
    with torch.no_grad():
        model.encoders[i].out.weight.zero_()


def frame_weighted_jrmse(motions, recons, part):
    return sum(len(m) * jrmse(m, r, part) for m, r in zip(motions, recons)) / sum(len(m) for m in motions)


def decode_with(tok, motion, part, series):
    """The clip decoded with ``part``'s series replaced, through the public Motion API."""
    tokens = tok.encode_motion(motion)
    tokens[part] = series
    return tok.decode_tokens(tokens, start_trans=motion.trans[0], betas=motion.betas,
                             fill=part_features(motion.to_features()))


# ---- input dependence ------------------------------------------------------------------------------

def test_input_dependence_matches_its_definition_and_sees_a_bias_only_encoder():
    torch.manual_seed(0)
    model = MGVQVAE(part_config("upper", scaled=False, **TINY)).eval()
    x = torch.from_numpy(np.stack([part_features(wavy_motion(32, s).to_features())["upper"] for s in range(5)]))
    before = input_dependence(model, x)
    with torch.no_grad():
        latents = [f.double().numpy() for f in model(x).latents]  # G x (B, N_i, D)
    for got, f in zip(before, latents):  # rms of the per-position std over windows / rms of the mean
        assert got == pytest.approx(np.sqrt(f.var(axis=0).mean() / (f.mean(axis=0) ** 2).mean()), rel=1e-6)
    assert min(before) > 1e-3  # random weights: every series depends on the input somewhat
    bias_only(model, 2)
    after = input_dependence(model, x)
    assert after[2] < 1e-9  # only the bias is left: nothing depends on the input
    assert after[:2] == pytest.approx(before[:2]) and after[3] == pytest.approx(before[3])
    assert max(input_dependence(model, x[:1].expand(3, -1, -1))) < 1e-9  # the same window three times


def test_input_dependence_refuses_a_single_window_and_unknown_parts():
    tok = bundle(("upper",))
    with pytest.raises(ValueError, match=r"B >= 2"):
        input_dependence(tok["upper"], torch.zeros(1, 16, 78))
    with pytest.raises(ValueError, match=r"'hands' is not in this tokenizer bundle.*\['upper'\]"):
        part_input_dependence(tok, "hands", torch.zeros(2, 16, 437))
    with pytest.raises(ValueError, match=r"\(B, T, 437\)"):
        part_input_dependence(tok, "upper", torch.zeros(2, 16, 78))


# ---- freeze_series and code use -----------------------------------------------------------------------

def test_freeze_series_replaces_only_that_series_with_its_most_frequent_token():
    series = [torch.tensor([5, 1, 5, 2, 1, 5]), torch.tensor([7, 3, 3]), torch.tensor([4, 9])]
    frozen = freeze_series(series, 1)
    assert frozen[0] is series[0] and frozen[2] is series[2]
    assert frozen[1].tolist() == [3, 3, 3] and series[1].tolist() == [7, 3, 3]  # the input is not changed
    assert freeze_series(series, 2)[2].tolist() == [4, 4]  # a tie: the lowest code
    assert freeze_series(series, 0, token=11)[0].tolist() == [11] * 6
    with pytest.raises(ValueError, match=r"in \[0, 3\)"):
        freeze_series(series, 3)


def test_series_usage_counts_codes_per_series():
    motions = [wavy_motion(40, 1), wavy_motion(24, 2)]
    tok = bundle(("upper",), motions=motions)
    bias_only(tok["upper"], 3)
    stats = series_usage(tok, motions, "upper")
    tokens = [torch.cat(s) for s in zip(*(tok.encode_motion(m)["upper"] for m in motions))]
    assert [s.tokens for s in stats] == [64, 32, 16, 8] and [s.frames_per_token for s in stats] == [1, 2, 4, 8]
    for s, t in zip(stats, tokens):
        assert s.distinct == len(set(t.tolist()))
        assert s.top_share == pytest.approx((t == s.top_token).float().mean().item())
        assert 1.0 <= s.perplexity <= s.distinct + 1e-4
    assert stats[3].distinct == 1 and stats[3].perplexity == pytest.approx(1.0) and stats[3].top_share == 1.0
    assert stats[0].distinct > 1


# ---- freeze effect and coarse-to-fine decoding ------------------------------------------------------------

def test_freeze_effect_matches_decoding_through_the_motion_api_and_a_constant_series_gives_exactly_one():
    motions = [wavy_motion(40, 1), wavy_motion(24, 2)]
    tok = bundle(("upper", "lower"), motions=motions)
    bias_only(tok["upper"], 3)  # series 3 of upper: one token everywhere
    report = freeze_effect(tok, motions)
    assert [(r.part, r.series) for r in report.rows] == [("upper", i) for i in range(4)] + \
        [("lower", i) for i in range(4)] + [("global", i) for i in range(4)]
    recons = [tok.reconstruct(m) for m in motions]
    for part in ("upper", "lower", "global"):
        assert report.full[part] == pytest.approx(frame_weighted_jrmse(motions, recons, part), rel=1e-5)
    const = report.row("upper", 3)
    assert const.ratio == 1.0 and const.error == pytest.approx(report.full["upper"], rel=1e-12)
    for part, src, i in (("upper", "upper", 1), ("lower", "lower", 0), ("global", "lower", 2)):
        frozen = [decode_with(tok, m, src, freeze_series(tok.encode_motion(m)[src], i)) for m in motions]
        want = frame_weighted_jrmse(motions, frozen, part)
        row = report.row(part, i)
        assert row.error == pytest.approx(want, rel=1e-5)
        assert row.ratio == pytest.approx(want / report.full[part], rel=1e-5) and row.ratio != 1.0
    assert report.annotated_clips == 0 and all(r.by_level == {} for r in report.rows)


def test_cumulative_decoding_goes_from_all_frozen_to_the_reconstruction():
    motions = [wavy_motion(40, 3), wavy_motion(21, 4)]
    tok = bundle(("upper", "lower"), motions=motions)
    report = cumulative_decoding(tok, motions)
    steps = report.steps("upper")
    assert [r.real_series for r in steps] == [(), (3,), (3, 2), (3, 2, 1), (3, 2, 1, 0)]
    assert [r.real_sizes for r in steps] == [(), (8,), (8, 4), (8, 4, 2), (8, 4, 2, 1)]
    recons = [tok.reconstruct(m) for m in motions]
    for part in ("upper", "lower", "global"):
        last = report.steps(part)[-1]
        assert last.error == pytest.approx(frame_weighted_jrmse(motions, recons, part), rel=1e-5) and last.ratio == 1.0
    floor = []
    for m in motions:  # every series of upper frozen, every other part real
        series = tok.encode_motion(m)["upper"]
        for i in range(4):
            series = freeze_series(series, i)
        floor.append(decode_with(tok, m, "upper", series))
    assert steps[0].error == pytest.approx(frame_weighted_jrmse(motions, floor, "upper"), rel=1e-5)
    half = []
    for m in motions:  # step 2: the two coarsest series real
        s = freeze_series(freeze_series(tok.encode_motion(m)["upper"], 0), 1)
        half.append(decode_with(tok, m, "upper", s))
    assert steps[2].error == pytest.approx(frame_weighted_jrmse(motions, half, "upper"), rel=1e-5)


# ---- gesture levels -------------------------------------------------------------------------------------

PRIMS = [
    {"label": "beat", "part": "upper", "level": "beat", "start": 2, "end": 6},
    {"label": "sweep", "part": "upper", "level": "phrase", "start": 4, "end": 12},  # overlaps the beat at 4, 5
    {"label": "hand_open", "part": "hands", "level": "word", "start": 0, "end": 20},  # another part: ignored
    {"label": "head_nod", "part": "upper", "level": "beat", "start": 18, "end": 25},  # cut at the clip's end
    {"label": "breath", "part": "upper", "level": "posture", "start": 14, "end": 17},
]


def test_level_masks_give_each_frame_the_level_of_its_shortest_gesture():
    masks = level_masks(PRIMS, "upper", 20)
    assert {c: int(m.sum()) for c, m in masks.items()} == {"beat": 6, "word": 0, "phrase": 6, "posture": 3, "none": 5}
    assert masks["beat"][4] and not masks["phrase"][4]  # the beat (4 frames) inside the sweep (8) names frame 4
    assert np.flatnonzero(masks["phrase"]).tolist() == list(range(6, 12))
    assert np.flatnonzero(masks["none"]).tolist() == [0, 1, 12, 13, 17]
    assert sum(masks.values()).tolist() == [1] * 20  # one level (or none) per frame
    assert int(level_masks(PRIMS, "hands", 20)["word"].sum()) == 20


def test_level_masks_rank_by_whole_length_and_tie_to_the_finer_level():
    prims = [{"part": "upper", "level": "phrase", "start": 0, "end": 6},
             {"part": "upper", "level": "word", "start": 3, "end": 9},  # as long: the finer level wins 3..5
             # a long gesture cut by the clip's start: 2 frames here, 40 in the clip it came from
             {"part": "upper", "level": "posture", "start": 0, "end": 2, "length": 40}]
    masks = level_masks(prims, "upper", 10)
    assert np.flatnonzero(masks["word"]).tolist() == list(range(3, 9))
    assert np.flatnonzero(masks["phrase"]).tolist() == [0, 1, 2] and not masks["posture"].any()


def test_level_masks_can_count_overlaps_for_both_levels():
    masks = level_masks(PRIMS, "upper", 20, exclusive=False)
    assert {c: int(m.sum()) for c, m in masks.items()} == {"beat": 6, "word": 0, "phrase": 8, "posture": 3, "none": 5}
    assert masks["beat"][4] and masks["phrase"][4] and not masks["none"][4]


def test_corpus_levels_split_each_part_and_the_hands_have_three():
    """Issue 31's bar on the shipped corpus's test clips: no level holds more than half a part's frames."""
    from m3g_lite.corpus import load_annotations
    from m3g_lite.data import Beat2Folder

    folder = Beat2Folder("data_samples")
    counts = {p: dict.fromkeys(COLUMNS[1:], 0) for p in ("upper", "hands")}
    for cid in folder.ids("test"):
        prims = load_annotations(f"data_samples/annotations/{cid}.json")
        T = len(Motion.load(folder.paths(cid).npz))
        for p in counts:
            for c, m in level_masks(prims, p, T).items():
                counts[p][c] += int(m.sum())
    for p, c in counts.items():
        total = sum(c.values())
        assert max(c[lv] for lv in ("beat", "word", "phrase", "posture")) <= total / 2, (p, c)
    assert sum(counts["hands"][lv] > 0 for lv in ("beat", "word", "phrase", "posture")) >= 3, counts["hands"]


def test_breakdown_by_level_on_hand_made_annotations():
    motions = {"a": wavy_motion(20, 5), "b": wavy_motion(16, 6)}
    tok = bundle(("upper",), motions=list(motions.values()))
    report = freeze_effect(tok, motions, annotations={"a": PRIMS})  # clip "b" is not annotated
    assert report.annotated_clips == 1 and report.clips == 2
    assert report.frames["upper"] == {"all": 36, "beat": 6, "word": 0, "phrase": 6, "posture": 3, "none": 5}
    row = report.row("upper", 0)
    assert set(row.by_level) == set(COLUMNS[1:]) and math.isnan(row.by_level["word"])
    m = motions["a"]  # the ratio on beat frames, from per-frame errors computed here
    n = 13 * 6
    gt = part_features(m.to_features())["upper"][:, :n]
    err_full = ((gt - part_features(tok.reconstruct(m).to_features())["upper"][:, :n]) ** 2).mean(1)
    frozen = decode_with(tok, m, "upper", freeze_series(tok.encode_motion(m)["upper"], 0))
    err_frozen = ((gt - part_features(frozen.to_features())["upper"][:, :n]) ** 2).mean(1)
    beat = level_masks(PRIMS, "upper", 20)["beat"]
    assert row.by_level["beat"] == pytest.approx(err_frozen[beat].sum() / err_full[beat].sum(), rel=1e-4)
    by_index = freeze_effect(tok, motions, annotations={0: PRIMS})  # keyed by the clip's position
    assert by_index.row("upper", 0).by_level["beat"] == pytest.approx(row.by_level["beat"])
    text = format_freeze_effect(report)
    assert "phrase" in text and "1 annotated" in text and text.splitlines()[-1].split() == \
        ["frames", "36", "6", "0", "6", "3", "5"]


def test_no_annotations_gives_the_overall_figures_only(tmp_path):
    motion = wavy_motion(24, 7)
    tok = bundle(("upper",), motions=[motion])
    for ann in (None, tmp_path):  # a folder without annotations/ (a BEAT2 download): no error
        report = cumulative_decoding(tok, [motion], annotations=ann)
        assert report.annotated_clips == 0 and all(r.by_level == {} for r in report.rows)
        assert report.frames["upper"]["all"] == 24
    text = format_cumulative(report)
    assert "no annotations" in text and "beat" not in text and "8+4+2+1" in text


def test_annotation_folder_is_read_by_clip_id_and_malformed_files_are_named(tmp_path):
    path = wavy_motion(20, 8).save(tmp_path / "smplxflame_30" / "c1.npz")
    motion = Motion.load(path)  # its id ("c1") comes from the file it was loaded from
    tok = bundle(("upper",), motions=[motion])
    (tmp_path / "annotations").mkdir()
    ann = tmp_path / "annotations" / "c1.json"
    ann.write_text(json.dumps({"id": "c1", "gestures": PRIMS}))
    report = freeze_effect(tok, [motion], annotations=tmp_path)
    assert report.annotated_clips == 1 and report.frames["upper"]["beat"] == 6
    ann.write_text(json.dumps({"id": "c1", "gestures": [{**PRIMS[0], "level": "huge"}]}))
    with pytest.raises(DataError, match=r"c1\.json: field 'gestures\[0\]\.level': expected one of beat, word"):
        freeze_effect(tok, [motion], annotations=tmp_path)
    ann.write_text("{not json")
    with pytest.raises(DataError, match=r"c1\.json: field 'file': expected valid JSON"):
        freeze_effect(tok, [motion], annotations=tmp_path)
    with pytest.raises(DataError, match=r"field 'annotations': expected a folder"):
        freeze_effect(tok, [motion], annotations=tmp_path / "missing")


def test_bad_inputs_say_what_was_expected():
    motion = wavy_motion(16, 9)
    tok = bundle(("upper",))
    with pytest.raises(ValueError, match=r"'lower' is not in this tokenizer bundle"):
        freeze_effect(tok, [motion], parts=["lower"])
    with pytest.raises(ValueError, match=r"'global'.*reported with 'lower'"):
        cumulative_decoding(tok, [motion], parts="global")
    with pytest.raises(DataError, match=r"field 'poses': expected a clip of at least 1 frame, got 0 frames"):
        freeze_effect(tok, [motion, Motion.rest(0)])
    with pytest.raises(ValueError, match=r"at least one motion clip"):
        series_usage(tok, [], "upper")
    bad = [{"label": "beat", "part": "upper", "level": "beat", "start": 5, "end": 5}]
    with pytest.raises(DataError, match=r"annotations\[0\]\[0\]': expected integer frames 0 <= start < end"):
        freeze_effect(tok, [motion], annotations={0: bad})
    with pytest.raises(DataError, match=r"integer frames"):
        freeze_effect(tok, [motion], annotations={0: [{**bad[0], "start": 1.5, "end": 4}]})
    with pytest.raises(DataError, match=r"part, level, start and end"):
        freeze_effect(tok, [motion], annotations={0: [{"part": "upper", "start": 0, "end": 3}]})


# ---- the one call ------------------------------------------------------------------------------------------

def test_carry_table_on_a_folder_shifts_gestures_to_the_held_out_end():
    """data_samples/slice has no test split: the last 20 % of its clip is held out, so are its gestures."""
    from m3g_lite.corpus import load_annotations

    tok = bundle(("upper", "hands"))
    table = carry_table(tok, "data_samples/slice", window=10)
    full = Motion.load("data_samples/slice/smplxflame_30/2_awb_0_99_99.npz")
    cut = int(len(full) * 0.8)
    masks = level_masks(load_annotations("data_samples/slice/annotations/2_awb_0_99_99.json"), "upper", len(full))
    want = {c: int(m[cut:].sum()) for c, m in masks.items()}
    assert table.freeze.frames["upper"] == {"all": len(full) - cut, **want}
    assert table.clip_ids == ("2_awb_0_99_99",) and table.windows == (len(full) - cut) // 10 == 3
    assert set(table.input_dependence) == {"upper", "hands"} and len(table.usage) == 8
    text = str(table)
    assert text == format_carry_table(table) and text.count("8 frames") >= 4


def test_shipped_checkpoint_on_one_held_out_clip():
    from m3g_lite.stage1 import tokenizers_from_checkpoint

    tok = tokenizers_from_checkpoint("checkpoints/tokenizer_mgvqvae.pt")
    clip = {"2_awb_0_1_1": Motion.load("data_samples/smplxflame_30/2_awb_0_1_1.npz").slice(0, 160)}
    table = carry_table(tok, clip, parts=("upper", "hands"), annotations="data_samples")
    G = tok["upper"].config.granularities
    assert table.freeze.annotated_clips == 1 and len(table.freeze.rows) == 2 * G
    assert len(table.cumulative.rows) == 2 * (G + 1)
    numbers = [r.ratio for r in table.freeze.rows + table.cumulative.rows] + \
        [r.error for r in table.cumulative.rows] + [v for d in table.input_dependence.values() for v in d]
    assert all(math.isfinite(v) for v in numbers)
    assert all(math.isfinite(v) or math.isnan(v) for r in table.freeze.rows for v in r.by_level.values())
    assert table.cumulative.steps("hands")[-1].ratio == 1.0
    assert "posture" in str(table)
