"""Perturbed recording (DART): the robot executes the operator's command plus noise, the label stays the operator's."""

from __future__ import annotations

import numpy as np
import pytest

from roboreel.cli.main import main
from roboreel.learn.data.align import align_episode
from roboreel.learn.data.spec import DatasetSpec
from roboreel.recorder.perturbation import Perturbation, PerturbationError, Perturber
from roboreel.replay.episode_reader import EpisodeReader
from roboreel.replay.index import episodes_in
from roboreel.schemas import codec
from roboreel.schemas.command import LABEL_TOPIC, Command

STILL = Command("ee_delta", np.zeros(6), 1.0)


def _noise(perturbation: Perturbation, seed: int, steps: int) -> np.ndarray:
    perturber = Perturber(perturbation, seed)
    return np.array([perturber.apply(STILL).values for _ in range(steps)])


def test_the_noise_has_the_asked_spread_and_correlation_and_each_seed_its_own():
    p = Perturbation(position=0.01, rotation=0.05, correlation=0.8)
    noise = _noise(p, seed=3, steps=20_000)
    np.testing.assert_allclose(noise[:, :3].std(axis=0), 0.01, rtol=0.1)
    np.testing.assert_allclose(noise[:, 3:].std(axis=0), 0.05, rtol=0.1)
    lag1 = [np.corrcoef(noise[1:, i], noise[:-1, i])[0, 1] for i in range(6)]
    np.testing.assert_allclose(lag1, 0.8, atol=0.03)
    np.testing.assert_array_equal(_noise(p, 3, 50), noise[:50])  # an episode's seed perturbs it the same way
    assert not np.allclose(_noise(p, 4, 50), noise[:50])


def test_the_gripper_is_never_perturbed_and_other_spaces_are_refused():
    perturber = Perturber(Perturbation(position=0.05, rotation=0.1), seed=0)
    assert all(perturber.apply(STILL).gripper == 1.0 for _ in range(100))
    with pytest.raises(PerturbationError, match="only ee_delta"):
        perturber.apply(Command("joint_position", np.zeros(7), -1.0))


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"position": -0.1}, "--perturb-position"),
        ({"rotation": float("nan")}, "--perturb-rotation"),
        ({"correlation": 1.0}, "--perturb-correlation"),
    ],
)
def test_settings_out_of_range_name_the_option(settings, message):
    with pytest.raises(PerturbationError, match=message):
        Perturbation(**settings)


def test_a_bad_setting_on_the_command_line_is_one_line_before_anything_starts(tmp_path, capsys):
    code = main(["record", "--task", "pick_place_cube", "--device", "scripted", "--out", str(tmp_path / "d"),
                 "--perturb-correlation", "1.5"])  # fmt: skip
    assert code == 2
    assert "--perturb-correlation takes a value in [0, 1)" in capsys.readouterr().err
    assert not (tmp_path / "d").exists()


def test_a_perturbed_recording_applies_the_noise_and_trains_on_the_operators_commands(tmp_path, capsys):
    out = tmp_path / "demos"
    noise = ["--perturb-position", "0.01", "--perturb-rotation", "0.05", "--perturb-correlation", "0.8"]
    code = main(["record", "--task", "pick_place_cube", "--device", "scripted", "--episodes", "1", "--out", str(out),
                 *noise])  # fmt: skip
    assert code == 0, capsys.readouterr()
    (path,) = episodes_in(out)
    with EpisodeReader(path) as episode:
        assert "ou position=0.01 m" in episode.metadata.extra["perturbation"]
        applied = {codec.to_ns(m.message.obs_stamp): m.message for m in episode.messages(["panda/action"])}
        labels = {codec.to_ns(m.message.obs_stamp): m.message for m in episode.messages([LABEL_TOPIC])}
    assert labels and set(labels) <= set(applied), "every label answers an observation the robot acted on"
    differences = np.array([np.subtract(applied[s].values, labels[s].values) for s in labels])
    assert all(applied[s].gripper == labels[s].gripper for s in labels)
    moved = np.linalg.norm(differences[:, :3], axis=1)
    assert np.median(moved) > 1e-3, "the robot executed the noisy commands, not the operator's"
    arrays = align_episode(path, DatasetSpec(episodes=str(out)))
    by_stamp = dict(zip(arrays["stamps"].tolist(), arrays["action"], strict=True))
    for stamp, label in labels.items():
        np.testing.assert_allclose(by_stamp[stamp], [*label.values, label.gripper], rtol=1e-6)
