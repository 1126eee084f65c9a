"""BC-Transformer: one token per modality per step (plus a learnable action token), a sinusoidal encoding of the
step, a transformer encoder; the action from the action token's output. Further tokens (per object, per region)
fit the same interface: ``tokens`` may be handed extra ones."""

from __future__ import annotations

import math

import torch
from torch import nn

from ...models.encoders import mlp
from ..bc.model import BCPolicy


def temporal_encoding(steps: int, dim: int, base: float) -> torch.Tensor:
    """Sinusoidal encoding of step indices (Vaswani et al., with ``base`` in place of 10000)."""
    position = torch.arange(steps, dtype=torch.float32)[:, None]
    freq = torch.exp(torch.arange(0, dim, 2, dtype=torch.float32) * (-math.log(base) / dim))
    pe = torch.zeros(steps, dim)
    pe[:, 0::2] = torch.sin(position * freq)
    pe[:, 1::2] = torch.cos(position * freq[: dim // 2])
    return pe


class BCTransformerPolicy(BCPolicy):
    def build(self, step_features: int) -> tuple[nn.Module, int]:
        c = self.config
        dims = self.encoder.dims()
        self.project = nn.ModuleDict({k.replace("/", "__"): nn.Linear(d, c.d_model) for k, d in dims.items()})
        self.modality = nn.Parameter(torch.zeros(len(dims), c.d_model))
        self.action_token = nn.Parameter(torch.zeros(1, 1, c.d_model))
        nn.init.normal_(self.modality, std=0.02)
        nn.init.normal_(self.action_token, std=0.02)
        layer = nn.TransformerEncoderLayer(c.d_model, c.heads, c.ffn, dropout=0.1, batch_first=True, norm_first=True)
        self.transformer = nn.TransformerEncoder(layer, c.layers, enable_nested_tensor=False)
        return mlp([c.d_model, *c.hidden]) if c.hidden else nn.Identity(), (c.hidden or (c.d_model,))[-1]

    def tokens(self, batch: dict[str, torch.Tensor], extra: torch.Tensor | None = None) -> torch.Tensor:
        """(N, T * modalities [+ extra], d_model) tokens, each with its modality and step encoded; ``extra`` tokens
        (N, K, d_model), e.g. one per object, are appended as they are."""
        encoded = self.encoder(batch)
        n, t = next(iter(encoded.values())).shape[:2]
        pe = temporal_encoding(t, self.config.d_model, self.config.pe_base).to(self.modality)
        per_step = [
            self.project[k.replace("/", "__")](v) + self.modality[i] + pe for i, (k, v) in enumerate(encoded.items())
        ]
        tokens = torch.stack(per_step, dim=2).reshape(n, -1, self.config.d_model)  # step-major order
        return tokens if extra is None else torch.cat([tokens, extra], dim=1)

    def features(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        tokens = self.tokens(batch)
        tokens = torch.cat([tokens, self.action_token.expand(len(tokens), -1, -1)], dim=1)
        return self.body(self.transformer(tokens)[:, -1])
