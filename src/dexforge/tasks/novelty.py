"""Novelty of a candidate description relative to a batch (used to pick among proposal samples).

With the optional ``text`` extra installed, novelty is measured the way diversity is reported: mean
cosine similarity under all-MiniLM-L6-v2 to the batch's earlier descriptions. Without it, the mean
Jaccard overlap of content words stands in.
"""

from __future__ import annotations

import numpy as np

from dexforge.errors import MissingExtraError


class NoveltyScorer:
    """``similarity(text)`` to the descriptions added so far (lower = more novel)."""

    def __init__(self, use_encoder: bool = True):
        self._texts: list[str] = []
        self._emb: list[np.ndarray] = []
        self._model = None
        self.kind = "lexical"
        if use_encoder:
            try:
                from dexforge.tasks.diversity import ENCODER, _encoder

                self._model = _encoder()
                self.kind = ENCODER
            except MissingExtraError:
                self._model = None

    def _embed(self, texts: list[str]) -> np.ndarray:
        e = np.asarray(self._model.encode(texts, convert_to_numpy=True, show_progress_bar=False), dtype=float)
        return e / np.linalg.norm(e, axis=1, keepdims=True).clip(1e-12)  # [N, D]

    def similarity(self, text: str) -> float:
        if not self._texts:
            return 0.0
        if self._model is not None:
            e = self._embed([text])[0]
            return float(np.mean(np.stack(self._emb) @ e))
        from dexforge.tasks.generator import content_words, lexical_overlap

        return lexical_overlap(text, [content_words(t) for t in self._texts])

    def add(self, text: str) -> None:
        self._texts.append(text)
        if self._model is not None:
            self._emb.append(self._embed([text])[0])
