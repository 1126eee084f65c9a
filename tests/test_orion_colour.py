"""The OpenCV localization backend: objects found by their colour, frame after frame, in a video without masks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from roboreel.learn.orion.colour_masks import colour_masks, parse_colours, sim_colours
from roboreel.learn.orion.video import Video, VideoError

RED, WHITE, TABLE = (200, 40, 30), (235, 235, 230), (190, 150, 100)


def _video(frames: int = 12) -> tuple[Video, list[np.ndarray]]:
    """A red square sliding over a tan table past a white disc, a second red square far off; shaded by half on
    its lower half (a face turned from the light)."""
    rgb = np.zeros((frames, 96, 96, 3), dtype=np.uint8)
    truth = []
    yy, xx = np.mgrid[:96, :96]
    for t in range(frames):
        image = np.full((96, 96, 3), TABLE, dtype=np.uint8)
        disc = (yy - 60) ** 2 + (xx - 60) ** 2 < 12**2
        image[disc] = WHITE
        square = (yy >= 20) & (yy < 32) & (xx >= 10 + 3 * t) & (xx < 22 + 3 * t)
        image[square] = RED
        image[square & (yy >= 26)] = (np.array(RED) * 0.6).astype(np.uint8)
        image[80:88, 84:92] = RED  # another red thing the square is not
        rgb[t] = image
        truth.append(square)
    video = Video(Path("synthetic.mcap"), "synthetic", "", np.arange(frames) * 10**8, rgb,
                  np.full((frames, 96, 96), 1000, np.uint16), np.eye(3), None, {})  # fmt: skip
    return video, truth


def test_each_object_is_found_by_its_colour_and_followed_not_confused_with_another_of_its_colour():
    video, truth = _video()
    found = colour_masks(video, {"cube": RED, "plate": WHITE})
    assert set(found.ids) == {"cube", "plate"}
    for t, square in enumerate(truth):
        mask = found.mask("cube", t)
        assert (mask & square).sum() / (mask | square).sum() > 0.9, f"frame {t}: the square, its shaded half too"
        assert not mask[80:88, 84:92].any(), "the other red thing is not the cube"
    disc = found.mask("plate", 5)
    assert disc.sum() > 0.9 * np.pi * 12**2 and not disc[:, :40].any()


def test_colours_are_named_as_hex_and_a_sim_tasks_come_from_its_scene():
    assert parse_colours(["cube_1=#c01010", "plate_1=FFFFFF"]) == {"cube_1": (192, 16, 16), "plate_1": (255, 255, 255)}
    with pytest.raises(VideoError, match=r"NAME=#RRGGBB"):
        parse_colours(["cube_1=red"])
    colours = sim_colours("pick_place_cube", ["cube_1", "plate_1"])
    (r, g, b), plate = colours["cube_1"], colours["plate_1"]
    assert r > 150 and g < 80 and b < 80, "the cube is red"
    assert min(plate) > 200, "the plate white"
