"""Observation encoders: an MLP for low-dimensional keys; a ResNet-18 with spatial-softmax keypoints for images;
``ObservationEncoder``, every modality of a window (what the BC family shares).

The ResNet is written here in plain torch (torchvision does not install beside this
torch); ``truncate`` drops its last stages so a small image keeps a spatial map, from which
the spatial softmax takes one expected (x, y) per feature channel (robomimic's keypoints).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import torch
from torch import nn


def mlp(sizes: Sequence[int], *, last_activation: bool = True) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(itertools.pairwise(sizes)):
        layers.append(nn.Linear(a, b))
        if last_activation or i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class BasicBlock(nn.Module):
    def __init__(self, inp: int, out: int, stride: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(inp, out, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(out)
        self.conv2 = nn.Conv2d(out, out, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(out)
        self.down = None
        if stride != 1 or inp != out:
            self.down = nn.Sequential(nn.Conv2d(inp, out, 1, stride, bias=False), nn.BatchNorm2d(out))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = torch.relu(self.bn1(self.conv1(x)))
        y = self.bn2(self.conv2(y))
        return torch.relu(y + (x if self.down is None else self.down(x)))


class ResNet18(nn.Module):
    """ResNet-18's convolutional trunk; ``stages`` (1-4) of its four residual stages are kept."""

    def __init__(self, stages: int = 4, in_channels: int = 3) -> None:
        super().__init__()
        widths = (64, 128, 256, 512)[:stages]
        self.stem = nn.Sequential(
            nn.Conv2d(in_channels, 64, 7, 2, 3, bias=False), nn.BatchNorm2d(64), nn.ReLU(), nn.MaxPool2d(3, 2, 1)
        )
        blocks, inp = [], 64
        for i, width in enumerate(widths):
            stride = 1 if i == 0 else 2
            blocks += [BasicBlock(inp, width, stride), BasicBlock(width, width, 1)]
            inp = width
        self.blocks = nn.Sequential(*blocks)
        self.channels = inp

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.blocks(self.stem(x))


class SpatialSoftmax(nn.Module):
    """Per channel, the softmax-weighted mean (x, y) position over the map, in [-1, 1]."""

    def __init__(self, channels: int, keypoints: int = 32) -> None:
        super().__init__()
        self.project = nn.Conv2d(channels, keypoints, 1)
        self.keypoints = keypoints

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.project(x)
        n, k, h, w = x.shape
        weights = torch.softmax(x.reshape(n, k, h * w), dim=-1)
        ys, xs = torch.meshgrid(torch.linspace(-1, 1, h), torch.linspace(-1, 1, w), indexing="ij")
        grid = torch.stack([xs.reshape(-1), ys.reshape(-1)], dim=-1).to(x)  # (h*w, 2)
        return (weights @ grid).reshape(n, k * 2)


class ImageEncoder(nn.Module):
    """uint8 images (N, 3, H, W) to a feature vector: scale to [0, 1], ResNet-18 trunk, keypoints, linear."""

    def __init__(self, features: int = 64, stages: int = 3, keypoints: int = 32) -> None:
        super().__init__()
        self.trunk = ResNet18(stages)
        self.keypoints = SpatialSoftmax(self.trunk.channels, keypoints)
        self.out = nn.Linear(keypoints * 2, features)
        self.features = features

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.out(self.keypoints(self.trunk(images.float() / 255.0)))


class ObservationEncoder(nn.Module):
    """Each modality of each step: low-dimensional keys as they are, cameras through an image encoder, and the
    instruction vector (``language``, one per sample) repeated at every step of the window."""

    def __init__(
        self,
        low_dims: dict[str, int],
        cameras: Sequence[str],
        image_features: int = 64,
        resnet_stages: int = 3,
        language_dim: int = 0,
    ) -> None:
        super().__init__()
        self.low_dims, self.cameras, self.language_dim = dict(low_dims), list(cameras), language_dim
        self.images = nn.ModuleDict({c: ImageEncoder(image_features, resnet_stages) for c in cameras})

    def dims(self) -> dict[str, int]:
        dims = {f"obs/{k}": d for k, d in self.low_dims.items()}
        dims |= {f"image/{c}": e.features for c, e in self.images.items()}
        return dims | ({"language": self.language_dim} if self.language_dim else {})

    def forward(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        out = {f"obs/{k}": batch[f"obs/{k}"].float() for k in self.low_dims}
        for camera, encoder in self.images.items():
            images = batch[f"image/{camera}"]
            n, t = images.shape[:2]
            out[f"image/{camera}"] = encoder(images.flatten(0, 1)).reshape(n, t, -1)
        if self.language_dim:
            n, t = next(iter(out.values())).shape[:2]
            out["language"] = batch["language"].float()[:, None].expand(n, t, -1)
        return out
