"""The behavioural-cloning family: BC, BC-RNN and BC-Transformer, over the same observation encoders and heads.

All three take a batch as ``learn.data`` gives it (``obs/<key>`` as (N, T, D), ``image/<camera>``
as (N, T, 3, H, W) uint8, ``action`` as (N, horizon, A), normalised) and predict the action
of the window's last step. BC looks at that step only; BC-RNN runs an LSTM over the window;
BC-Transformer makes one token per modality per step (plus a learnable action token) with a
sinusoidal encoding of the step, so further tokens (per object, per region) fit the same
interface: ``tokens`` may be handed extra ones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import nn

from .encoders import ImageEncoder, mlp
from .heads import DeterministicHead, GMMHead

POLICIES = ("bc", "bc_rnn", "bc_transformer")


@dataclass(frozen=True)
class ModelConfig:
    policy: str = "bc_rnn"
    head: str = "gmm"  # gmm | deterministic
    modes: int = 5
    min_std: float = 1e-4
    gmm_acting: str = "mode"  # mode | sample (heads.GMMHead)
    hidden: tuple[int, ...] = (1024, 1024)  # BC's MLP, and the MLP before the head of the others
    rnn_hidden: int = 400
    rnn_layers: int = 2
    sequence_loss: bool = False  # BC-RNN: supervise every step of the window (robomimic), not only the last
    d_model: int = 384
    layers: int = 4
    heads: int = 6
    ffn: int = 1024
    pe_base: float = 10.0  # the temporal encoding's frequency base
    image_features: int = 64
    resnet_stages: int = 3

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise ValueError(f"unknown policy {self.policy!r}; known: {', '.join(POLICIES)}")
        if self.head not in ("gmm", "deterministic"):
            raise ValueError(f"unknown head {self.head!r}; known: gmm, deterministic")


def _head(config: ModelConfig, features: int, action_dim: int) -> nn.Module:
    if config.head == "gmm":
        return GMMHead(features, action_dim, config.modes, config.min_std, config.gmm_acting)
    return DeterministicHead(features, action_dim)


class ObservationEncoder(nn.Module):
    """Each modality of each step: low-dimensional keys as they are, cameras through an image encoder."""

    def __init__(self, low_dims: dict[str, int], cameras: list[str], config: ModelConfig) -> None:
        super().__init__()
        self.low_dims, self.cameras = dict(low_dims), list(cameras)
        self.images = nn.ModuleDict({c: ImageEncoder(config.image_features, config.resnet_stages) for c in cameras})

    def dims(self) -> dict[str, int]:
        return {f"obs/{k}": d for k, d in self.low_dims.items()} | {
            f"image/{c}": e.features for c, e in self.images.items()
        }

    def forward(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        out = {f"obs/{k}": batch[f"obs/{k}"].float() for k in self.low_dims}
        for camera, encoder in self.images.items():
            images = batch[f"image/{camera}"]
            n, t = images.shape[:2]
            out[f"image/{camera}"] = encoder(images.flatten(0, 1)).reshape(n, t, -1)
        return out


#: The batch key of the actions answering each observation of the window (``learn.data.dataset``).
WINDOW_ACTIONS = "window_action"


class BCPolicy(nn.Module):
    """What the three share: the encoder, the head, the loss and acting; subclasses turn a window into features."""

    def __init__(self, low_dims: dict[str, int], cameras: list[str], action_dim: int, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        self.encoder = ObservationEncoder(low_dims, cameras, config)
        self.body, features = self.build(sum(self.encoder.dims().values()))
        self.head = _head(config, features, action_dim)

    def build(self, step_features: int) -> tuple[nn.Module, int]:
        return mlp([step_features, *self.config.hidden]), self.config.hidden[-1]

    def features(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        steps = torch.cat(list(self.encoder(batch).values()), dim=-1)  # (N, T, F)
        return self.body(steps[:, -1])

    def loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.head.loss(self.features(batch), batch["action"][:, 0].float())

    def forward(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """The training loss (``forward`` is what DistributedDataParallel wraps to average the gradients)."""
        return self.loss(batch)

    @torch.no_grad()
    def act(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.head.act(self.features(batch))


class BCRNNPolicy(BCPolicy):
    def build(self, step_features: int) -> tuple[nn.Module, int]:
        c = self.config
        self.rnn = nn.LSTM(step_features, c.rnn_hidden, c.rnn_layers, batch_first=True)
        return mlp([c.rnn_hidden, *c.hidden]) if c.hidden else nn.Identity(), (c.hidden or (c.rnn_hidden,))[-1]

    def step_features(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """(N, T, F): the LSTM's output at every step of the window."""
        out, _ = self.rnn(torch.cat(list(self.encoder(batch).values()), dim=-1))
        return self.body(out)

    def features(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.step_features(batch)[:, -1]

    def loss(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """With ``sequence_loss``, every step of the window is supervised with the action that answered it
        (robomimic's BC-RNN), not only the last. More signal per sequence, but on 50 scripted demonstrations of
        ``pick_place_cube`` it overfit sooner (validation NLL rising from step 2,500 at lr 1e-3) and succeeded
        62% of the time against 86% for the last step alone (6,000 steps, 50 rollouts), so it is off by default."""
        if not self.config.sequence_loss:
            return super().loss(batch)
        return self.head.loss(self.step_features(batch), batch[WINDOW_ACTIONS].float())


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


def make_policy(config: ModelConfig, low_dims: dict[str, int], cameras: list[str], action_dim: int) -> BCPolicy:
    kind = {"bc": BCPolicy, "bc_rnn": BCRNNPolicy, "bc_transformer": BCTransformerPolicy}[config.policy]
    return kind(low_dims, cameras, action_dim, config)
