"""tools/analyze_scales.py: Table 1's variants and numbers, the markdown file and Fig. 4's grid."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))

import analyze_scales as A  # noqa: E402

from msq.motion import Motion  # noqa: E402
from msq.tokenizer import MSQTokenizer  # noqa: E402
from msq.train import data as D  # noqa: E402
from msq.train.evaluate import windows_tensor  # noqa: E402
from msq.train.metrics import evaluate_reconstruction  # noqa: E402


@pytest.fixture(scope="module")
def setup(tmp_path_factory) -> tuple[Path, Path, MSQTokenizer]:
    """A tiny untrained two-scale joints66 tokenizer and two 1 s random-walk held-out motions."""
    torch.manual_seed(0)
    root = tmp_path_factory.mktemp("scales")
    model = MSQTokenizer(representation="joints66", width=16, depth=1, latent_dim=8, scales="2")
    model.save_pretrained(root / "tok")
    rng = np.random.default_rng(0)
    for i in range(2):
        j = np.cumsum(rng.normal(scale=0.01, size=(30, 22, 3)), 0) + np.array([0, 0, 1.0])
        Motion(j.astype(np.float32), 30.0).save(root / "held" / f"seed_{i:06d}.npz")
    return root / "tok", root / "held", MSQTokenizer.from_pretrained(root / "tok")


def test_variants_follow_the_paper() -> None:
    assert A.table_variants(3) == [
        ("MSQ(1,1)", [0]), ("MSQ(1,2)", [0, 1]), ("MSQ(1,3)", [0, 1, 2]),
        ("without MSQ(1)", [1, 2]), ("without MSQ(2)", [0, 2]), ("without MSQ(3)", [0, 1])]
    assert [n for n, _ in A.figure_variants(3)] == ["MSQ(1,1)", "MSQ(1,2)", "MSQ(1,3)",
                                                   "without MSQ(1)"]


def test_table_rows_are_the_decoded_subsets(setup) -> None:
    _, held, model = setup
    clips = D.load_clips(held, "joints66", model.fps, model.dim)
    x, n = windows_tensor(clips, 30)
    rows = {r["name"]: r for r in A.scale_table(model, x, n)}
    full = evaluate_reconstruction(model, x, n)
    assert rows["MSQ(1,2)"]["mpjpe_mm"] == pytest.approx(full["mpjpe_mm"], rel=1e-6)
    # dropping the last scale decodes exactly MSQ(1,1)
    assert rows["without MSQ(2)"]["mpjpe_mm"] == pytest.approx(rows["MSQ(1,1)"]["mpjpe_mm"])
    assert rows["without MSQ(1)"]["mpjpe_mm"] != pytest.approx(rows["MSQ(1,1)"]["mpjpe_mm"])
    md = A.markdown_table(list(rows.values()), "t")
    assert "| without MSQ(1) | 2 | " in md and "| MSQ(1,2) | 1,2 | " in md


def test_variant_joints_start_from_the_ground_truth(setup) -> None:
    _, held, model = setup
    feats = D.load_clips(held, "joints66", model.fps, model.dim)[0].features
    out = A.variant_joints(model, feats)
    assert [n for n, _ in out] == ["ground truth", "MSQ(1,1)", "MSQ(1,2)", "without MSQ(1)"]
    rep = model.representation
    np.testing.assert_allclose(out[0][1], rep.decode(feats), atol=1e-6)
    x = torch.as_tensor(feats)
    full = rep.decode(model.decode(model.encode(x), lengths=[len(x)]).numpy())
    np.testing.assert_allclose(out[2][1], full, atol=1e-5)


def test_main_writes_markdown_and_figure(setup, tmp_path: Path, capsys) -> None:
    from PIL import Image

    tok, held, _ = setup
    md, png = tmp_path / "t1.md", tmp_path / "fig4.png"
    assert A.main(["--checkpoint", str(tok), "--heldout", str(held), "--window", "30",
                   "--out-md", str(md), "--figure", str(png), "--figure-frames", "3"]) == 0
    table = [line for line in md.read_text().splitlines() if line.startswith("| ")]
    assert len(table) == 1 + 4  # header + MSQ(1,1), MSQ(1,2), without MSQ(1), without MSQ(2)
    assert md.read_text() in capsys.readouterr().out
    with Image.open(png) as im:
        # 4 rows (ground truth + 3 variants) x 3 frames, 2.4 in per panel, 1.6 in of labels
        assert im.size == (round((2.4 * 3 + 1.6) * 80), round(2.4 * 4 * 80))
        pixels = np.asarray(im.convert("RGB"))
    assert (pixels.min(-1) < 100).sum() > 500  # skeletons were drawn
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig4.png", "t1.md"]


def test_bad_arguments_are_refused(setup, tmp_path: Path) -> None:
    tok, held, _ = setup
    with pytest.raises(SystemExit):
        A.main(["--checkpoint", str(tok), "--heldout", str(held), "--figure",
                str(tmp_path / "f.jpg")])
    with pytest.raises(SystemExit):
        A.main(["--checkpoint", str(tok), "--heldout", str(held), "--window", "30",
                "--figure", str(tmp_path / "f.png"), "--motion", "5"])
    assert not (tmp_path / "f.png").exists()
