"""`Evaluator`: the trained text-motion evaluator as a tool, and the table row of a set.

    ev = Evaluator.from_pretrained("checkpoints/msq-eval")
    m = ev.embed_motion(feats, lengths)        # (N, T, 263) h3d263 at 20 fps -> (N, 256)
    t = ev.embed_text(["a person sits down"])  # -> (1, 256)
    row = ev.score_set(feats, lengths, texts, real_feats=..., real_lengths=...)

A checkpoint folder holds `model.safetensors` (float32 weights) and `config.json` (format
"msq-eval", the `EvaluatorConfig` with the feature normalisation stats, and the text model it
was trained with); no pickle anywhere (`msq.eval.model.save_evaluator` / `load_evaluator`).

`score_set` repeats the batch-level metrics (R-precision, MM-Dist, Diversity) `repeats` times
over fresh shuffles and reports mean and 95% half-width (`<name>_ci`); the generation itself is
the caller's, so its own run-to-run spread is added by calling `score_set` per run and feeding
the figures to `metrics.confidence_interval`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from msq.eval import metrics as M
from msq.eval.model import TextMotionEvaluator, load_evaluator
from msq.metrics import foot_skating


def pad_features(clips: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Stack `(T_i, D)` arrays, zero-padded: `(feats (N, max T, D), lengths (N,))`."""
    if not clips:
        raise ValueError("no motions given")
    width = max(len(c) for c in clips)
    out = np.zeros((len(clips), width, clips[0].shape[1]), np.float32)
    for i, c in enumerate(clips):
        out[i, : len(c)] = c
    return out, np.array([len(c) for c in clips], np.int64)


class Evaluator:
    """A trained `TextMotionEvaluator` plus the frozen text encoder it reads captions with."""

    def __init__(self, model: TextMotionEvaluator, text_model: str | None = None,
                 batch_size: int = 256) -> None:
        self.model = model.eval()
        self.text_model = text_model  # None = msq.text's default (MiniLM)
        self.batch_size = int(batch_size)
        self._text = None

    @classmethod
    def from_pretrained(cls, directory: str | os.PathLike) -> Evaluator:
        model, payload = load_evaluator(directory)
        return cls(model, payload.get("text_model"))

    def save_pretrained(self, directory: str | os.PathLike) -> Path:
        return self.model.save_pretrained(directory, {"text_model": self.text_model})

    @property
    def text_encoder(self):
        if self._text is None:
            from msq.text import TextEncoder

            self._text = TextEncoder(self.text_model)
        return self._text

    @torch.inference_mode()
    def embed_motion(self, feats: np.ndarray | torch.Tensor,
                     lengths: np.ndarray | torch.Tensor | Sequence[int]) -> np.ndarray:
        """`feats (N, T, 263)` raw h3d263 at 20 fps (zero-padded), `lengths (N,)` real frames
        -> `(N, embed_dim)` float32 unit vectors."""
        x = torch.as_tensor(np.asarray(feats, np.float32))
        n = torch.as_tensor(np.asarray(lengths), dtype=torch.int64)
        if n.ndim != 1 or x.ndim < 1 or len(n) != len(x):
            raise ValueError(f"embed_motion: {len(x)} motions but {tuple(n.shape)} lengths; "
                             "expected one length per motion")
        out = [self.model.encode_motion(x[a:a + self.batch_size], n[a:a + self.batch_size])
               for a in range(0, len(x), self.batch_size)]
        return torch.cat(out).numpy()

    @torch.inference_mode()
    def embed_sentences(self, sentence: np.ndarray | torch.Tensor) -> np.ndarray:
        """Frozen caption embeddings `(N, 384)` -> `(N, embed_dim)`."""
        return self.model.encode_text(torch.as_tensor(np.asarray(sentence, np.float32))).numpy()

    def embed_text(self, texts: Sequence[str]) -> np.ndarray:
        """Captions -> `(N, embed_dim)` float32 unit vectors."""
        if isinstance(texts, str):
            texts = [texts]
        chunks = [self.text_encoder.encode(list(texts[a:a + self.batch_size]))[0]
                  for a in range(0, len(texts), self.batch_size)]
        return self.embed_sentences(torch.cat(chunks))

    def score_set(self, feats: np.ndarray, lengths: np.ndarray, texts: Sequence[str],
                  real_feats: np.ndarray | None = None, real_lengths: np.ndarray | None = None,
                  mm_feats: np.ndarray | None = None, mm_lengths: np.ndarray | None = None,
                  repeats: int = 20, seed: int = 0, batch_size: int = 32,
                  skating: bool = True) -> dict[str, float]:
        """The table row of one set of motions `feats (N, T, 263)`, `lengths (N,)` generated
        for (or, for the "Real" row, captioned by) `texts` (N captions).

        Keys: top1/top2/top3 and mm_dist (R-precision, batches of `batch_size` or all N when
        fewer; a caption repeated verbatim for another motion is not a competitor), diversity,
        each with `_ci`; fid against `real_feats`/`real_lengths` when given; multimodality when
        `mm_feats (K, G, T, 263)` and `mm_lengths (K, G)` are given; foot_skating unless
        `skating=False`: the mean over the decoded motions of `msq.metrics.foot_skating`'s
        `ratio` (GMD's skating ratio: the fraction of frame steps in which a planted foot joint
        slides faster than 0.5 m/s); n (motions)."""
        feats = np.asarray(feats, np.float32)
        lengths = np.asarray(lengths, np.int64)
        if len(texts) != len(feats) or len(lengths) != len(feats):
            raise ValueError(f"score_set: {len(feats)} motions, {len(lengths)} lengths and "
                             f"{len(texts)} texts; expected one length and one text per motion")
        rng = np.random.default_rng(seed)
        m_emb, t_emb = self.embed_motion(feats, lengths), self.embed_text(list(texts))
        bs = min(batch_size, len(feats))
        ids = np.unique(np.asarray(texts), return_inverse=True)[1]  # same caption, same id
        runs: dict[str, list[float]] = {}
        for _ in range(repeats):
            rp = M.r_precision(m_emb, t_emb, batch_size=bs, rng=rng, text_ids=ids)
            rp["diversity"] = M.diversity(m_emb, rng)
            for k, v in rp.items():
                runs.setdefault(k, []).append(v)
        row: dict[str, float] = {"n": float(len(feats)), "batch_size": float(bs)}
        for k, v in runs.items():
            row[k], row[f"{k}_ci"] = M.confidence_interval(v)
        if real_feats is not None:
            if real_lengths is None:
                raise ValueError("score_set: real_feats given without real_lengths")
            row["fid"] = M.frechet_distance(m_emb, self.embed_motion(real_feats, real_lengths))
        if mm_feats is not None:
            if mm_lengths is None:
                raise ValueError("score_set: mm_feats given without mm_lengths")
            k, g = np.asarray(mm_lengths).shape
            flat = np.asarray(mm_feats, np.float32).reshape(k * g, *np.shape(mm_feats)[2:])
            emb = self.embed_motion(flat, np.asarray(mm_lengths).reshape(-1))
            row["multimodality"] = M.multimodality(emb.reshape(k, g, -1), rng)
        if skating:
            row["foot_skating"] = self._skating(feats, lengths)
        return row

    def _skating(self, feats: np.ndarray, lengths: np.ndarray) -> float:
        from msq.representation import get_representation

        fps = self.model.config.fps
        rep = get_representation("h3d263", fps=fps)
        ratios = [foot_skating(rep.decode(f[: int(n)]), fps).ratio
                  for f, n in zip(feats, lengths, strict=True) if n >= 2]
        return float(np.mean(ratios)) if ratios else float("nan")
