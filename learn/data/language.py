"""Language instructions as a conditioning input: one fixed vector per instruction, from a pluggable text encoder.

A multi-task dataset holds episodes of several tasks, each with its ``language_instruction``
(episode metadata); a policy trained on it is told which task to do by that vector, given
with every sample of the episode and, when acting, at ``Actor.reset(language)``. The encoder
is frozen: the vectors are computed once per episode, not learnt.

- ``hashing``: scikit-learn's ``HashingVectorizer`` over
  words and word pairs, L2-normalised. Deterministic, no vocabulary to fit, no weights, so
  a checkpoint embeds an instruction it never saw the same way on any machine.
- ``model2vec``: a static sentence-embedding model in model2vec's folder layout, read only
  from the local folder ``path`` names: ``model.safetensors`` (the token embeddings, and
  optional per-token weights), ``tokenizer.json`` (Hugging Face ``tokenizers``' format,
  parsed, never executed) and ``config.json`` (``normalize``). A sentence is the mean of its
  tokens' embeddings, as model2vec computes it.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Protocol

import numpy as np

from ..settings import bounded


@dataclass(frozen=True)
class LanguageConfig:
    encoder: Literal["none", "hashing", "model2vec"] = "none"  # none: the policy is not told the task
    features: int = bounded(256, ge=1)  # hashing: the vector's size
    path: str = ""  # model2vec: the local folder of the model


class TextEncoder(Protocol):
    dim: int

    def encode(self, texts: list[str]) -> np.ndarray:
        """(len(texts), dim) float32, the same vector for the same text every time."""


class HashingText:
    def __init__(self, features: int) -> None:
        from sklearn.feature_extraction.text import HashingVectorizer

        self.dim = features
        self.vectorizer = HashingVectorizer(n_features=features, ngram_range=(1, 2), alternate_sign=False, norm="l2")

    def encode(self, texts: list[str]) -> np.ndarray:
        return self.vectorizer.transform(texts).toarray().astype(np.float32)


class Model2VecText:
    def __init__(self, path: str) -> None:
        from safetensors.numpy import load_file
        from tokenizers import Tokenizer

        folder = Path(path)
        files = [folder / n for n in ("model.safetensors", "tokenizer.json", "config.json")]
        missing = [f.name for f in files if not f.is_file()]
        if not path or missing:
            raise FileNotFoundError(
                f"language.path {path!r} is not a model2vec folder (missing {', '.join(missing) or 'the folder'}); "
                "give the local folder holding model.safetensors, tokenizer.json and config.json"
            )
        tensors = load_file(files[0])
        self.embeddings = tensors["embeddings"].astype(np.float32)
        self.weights = tensors.get("weights")
        self.tokenizer = Tokenizer.from_file(str(files[1]))
        self.normalize = bool(json.loads(files[2].read_text()).get("normalize", False))
        unknown = json.loads(files[1].read_text()).get("model", {}).get("unk_token")
        self.unknown = self.tokenizer.token_to_id(unknown) if unknown else None  # dropped, as model2vec does
        self.dim = int(self.embeddings.shape[1])

    def encode(self, texts: list[str]) -> np.ndarray:
        out = np.zeros((len(texts), self.dim), dtype=np.float32)
        for i, encoding in enumerate(self.tokenizer.encode_batch(texts, add_special_tokens=False)):
            ids = [t for t in encoding.ids if t != self.unknown]
            if ids:
                rows = self.embeddings[ids] * (1.0 if self.weights is None else self.weights[ids][:, None])
                out[i] = rows.mean(0)
        if self.normalize:
            out /= np.linalg.norm(out, axis=1, keepdims=True) + 1e-32
        return out


#: Text encoders by the name ``language.encoder`` gives; a new backend is one more entry.
ENCODERS: dict[str, Callable[[LanguageConfig], TextEncoder]] = {
    "hashing": lambda config: HashingText(config.features),
    "model2vec": lambda config: Model2VecText(config.path),
}


def text_encoder(config: LanguageConfig) -> TextEncoder | None:
    """The encoder ``config`` names, or None when the policy is not conditioned on language."""
    return None if config.encoder == "none" else ENCODERS[config.encoder](config)
