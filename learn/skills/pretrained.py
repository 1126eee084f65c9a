"""A pretrained image encoder as discovery's features: an exported torch program loaded from a local path.

Nothing is downloaded: the user exports the encoder they want (a DINOv2, an R3M, a ResNet of
their own) with ``torch.export.export`` and ``torch.export.save`` to a ``.pt2`` file, taking
(N, 3, H, W) float images in [0, 1] and giving (N, D) embeddings, and names it in
``discovery.encoder``. An exported program loads without the code that defined the model
(TorchScript, which did too, is deprecated). Frames go in batches of ``ENCODER_BATCH``, the
last padded, so a program exported for that batch size works as well as one with a dynamic
batch.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ..errors import ConfigError

#: Frames per call of the encoder (the batch size a program exported without a dynamic batch must take).
ENCODER_BATCH = 64

FIX = "export it with torch.export.save(torch.export.export(model, (torch.zeros(64, 3, H, W),)), PATH)"


def load_encoder(encoder: str) -> torch.nn.Module:
    path = Path(encoder)
    if not encoder or not path.is_file():
        raise ConfigError(f"discovery.features=pretrained reads an image encoder from discovery.encoder, and "
                          f"{str(path)!r} is no file; {FIX}", "discovery.encoder")  # fmt: skip
    try:
        return torch.export.load(str(path)).module()
    except Exception as exc:  # a file torch cannot read as a program, whatever it is
        raise ConfigError(f"{path} is not an exported torch program ({exc}); {FIX}", "discovery.encoder") from exc


def pretrained_features(frames: dict[str, np.ndarray], encoder: str) -> np.ndarray:
    """(rows, D * cameras): the embedding of every row of every camera's frames (rows, H, W, 3 uint8), side by side."""
    model = load_encoder(encoder)
    out = []
    with torch.no_grad():
        for camera_frames in frames.values():
            rows = []
            for start in range(0, len(camera_frames), ENCODER_BATCH):
                chunk = torch.from_numpy(camera_frames[start : start + ENCODER_BATCH]).permute(0, 3, 1, 2) / 255.0
                padded = torch.zeros(ENCODER_BATCH, *chunk.shape[1:])
                padded[: len(chunk)] = chunk
                rows.append(model(padded).reshape(ENCODER_BATCH, -1)[: len(chunk)].numpy())
            out.append(np.concatenate(rows))
    return np.concatenate(out, axis=1).astype(np.float64)
