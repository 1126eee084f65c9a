"""Datasets from episodes: alignment through obs_stamp, the content-hash cache, splits, windows, statistics."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from roboreel.learn.data.align import DatasetError, align_episode
from roboreel.learn.data.cache import EpisodeCache
from roboreel.learn.data.dataset import batched, build_datasets
from roboreel.learn.data.spec import DatasetSpec
from roboreel.recorder.episode_writer import EpisodeWriter
from roboreel.recorder.synthetic import SyntheticSpec, write_synthetic_episode
from roboreel.schemas import builders
from roboreel.schemas.command import Command
from roboreel.schemas.episode_meta import EpisodeMetadata
from roboreel.schemas.messages import JointStates, PoseInFrame
from tests.conftest import T0

MS = 1_000_000
STEPS = 12


def _joints(names: list[str], value: float, stamp: int) -> JointStates:
    msg = JointStates()
    for name in names:
        msg.joints.add(name=name, position=value)
    return builders.stamped(msg, stamp)


def write_known_episode(
    directory: Path,
    name: str,
    *,
    offset: float = 0.0,
    objects: bool = True,
    tf: bool = True,
    gripper=lambda k: (-1) ** k,
    language: str = "",
    articulated: bool = False,
) -> Path:
    """Joint states at 100 Hz whose position is their index; TCP, objects and actions at 20 Hz numbered by step;
    each action answers the observation 3 ms before it. One joint state stamped 1 ns after an obs_stamp
    carries -999: alignment must never take it."""
    arm = [f"panda_joint{i}" for i in range(1, 8)]
    meta = EpisodeMetadata(episode_id=name, task_id="known", language_instruction=language, outcome="unknown")
    writer = EpisodeWriter(directory, meta)
    if tf:  # where the TCP's frame is in the world, as a robot node publishes it
        base = np.eye(4)
        base[:3, 3] = [-0.5, 0.0, 0.8]
        writer.write("panda/tf", builders.frame_transforms("world", {"panda_link0": base}, T0), log_time=T0)
    for i in range(STEPS * 5 + 5):
        stamp = T0 + i * 10 * MS
        writer.write("panda/joint_states", _joints(arm, i + offset, stamp), log_time=stamp)
        writer.write("panda/gripper", _joints(["f1", "f2"], i * 0.001, stamp), log_time=stamp)
        if i % 5 == 0:
            k = i // 5
            pose = PoseInFrame(frame_id="panda_link0")
            pose.pose.position.x, pose.pose.orientation.w = float(k), 1.0
            writer.write("panda/ee_pose", builders.stamped(pose, stamp), log_time=stamp)
            if objects:
                poses = {"b_block": [-k, 0, 0, 1, 0, 0, 0], "a_block": [k, 0, 0, 1, 0, 0, 0]}
                joints = {"b_block": {"lid": 0.1 * k, "knob": -k}, "a_block": {"door": 2 * k}} if articulated else None
                states = builders.object_states(poses, stamp, joints=joints)
                writer.write("panda/object_states", states, log_time=stamp)
            obs = stamp + 3 * MS
            if k == 3:
                writer.write("panda/joint_states", _joints(arm, -999.0, obs + 1), log_time=obs + 1)
            action = Command("ee_delta", np.array([k, 0, 0, 0, 0, 0.0]), gripper(k)).to_action(
                stamp=obs, obs_stamp=obs, source="test"
            )
            if k < STEPS:
                writer.write("panda/action", action, log_time=obs)
    return writer.close("success")


def test_observations_are_the_latest_at_or_before_each_actions_obs_stamp(tmp_path):
    path = write_known_episode(tmp_path, "known")
    arrays = align_episode(path, DatasetSpec(episodes=str(tmp_path)))
    k = np.arange(STEPS)
    np.testing.assert_array_equal(arrays["stamps"], T0 + k * 50 * MS + 3 * MS)
    np.testing.assert_array_equal(arrays["action"][:, 0], k)
    np.testing.assert_array_equal(arrays["action"][:, -1], (-1.0) ** k)
    np.testing.assert_array_equal(arrays["obs/joint_pos"], np.repeat(5 * k[:, None], 7, axis=1))  # never -999
    np.testing.assert_allclose(arrays["obs/gripper"][:, 0], 5 * k * 0.001, rtol=1e-6)
    np.testing.assert_array_equal(arrays["obs/ee_pos"][:, 0], k)
    np.testing.assert_array_equal(arrays["obs/ee_quat"][0], [1, 0, 0, 0])
    assert arrays["obs/objects"].shape == (STEPS, 14)
    np.testing.assert_array_equal(arrays["obs/objects"][:, 0], k)  # a_block first: objects are in name order
    np.testing.assert_array_equal(arrays["obs/objects"][:, 7], -k)


def test_a_lower_control_rate_keeps_every_other_step(tmp_path):
    path = write_known_episode(tmp_path, "known")
    arrays = align_episode(path, DatasetSpec(episodes=str(tmp_path), control_hz=10.0))
    np.testing.assert_array_equal(arrays["action"][:, 0], np.arange(0, STEPS, 2))


def test_an_episode_missing_a_stream_is_named_in_the_error(tmp_path):
    path = write_known_episode(tmp_path, "no_objects", objects=False)
    with pytest.raises(
        DatasetError, match=r"no_objects\.mcap: no panda/object_states, needed for the observation 'objects'"
    ):
        align_episode(path, DatasetSpec(episodes=str(tmp_path)))


def test_objects_from_the_hand_need_the_base_pose_and_say_so(tmp_path):
    spec = DatasetSpec(episodes=str(tmp_path), obs_keys=("objects_rel",))
    rel = align_episode(write_known_episode(tmp_path, "tf"), spec)["obs/objects_rel"].reshape(-1, 2, 3)
    k = np.arange(STEPS)  # the TCP is at x = k in the base frame, the base at (-0.5, 0, 0.8) in the world
    np.testing.assert_allclose(rel[:, 0], np.tile([0.5, 0.0, -0.8], (STEPS, 1)), atol=1e-6)  # a_block at x = k
    np.testing.assert_allclose(rel[:, 1, 0], -2 * k + 0.5, atol=1e-5)  # b_block at x = -k
    path = write_known_episode(tmp_path / "other", "no-tf", tf=False)
    with pytest.raises(DatasetError, match=r"no panda_link0 in panda/tf, needed for objects_rel"):
        align_episode(path, spec)


def test_articulations_are_every_joint_by_part_and_name_and_an_episode_without_them_says_so(tmp_path):
    spec = DatasetSpec(episodes=str(tmp_path), obs_keys=("articulations",))
    rows = align_episode(write_known_episode(tmp_path, "joints", articulated=True), spec)["obs/articulations"]
    k = np.arange(len(rows), dtype=np.float32)
    np.testing.assert_allclose(rows, np.stack([2 * k, -k, 0.1 * k], axis=1), atol=1e-6)  # a.door, b.knob, b.lid
    with pytest.raises(DatasetError, match=r"plain.*obs/articulations holds no values.*leave it out of obs_keys"):
        align_episode(write_known_episode(tmp_path, "plain"), spec)


def test_the_cache_decodes_once_and_again_when_the_episode_changes(tmp_path):
    episodes, cache_dir = tmp_path / "episodes", tmp_path / "cache"
    episodes.mkdir()
    spec = DatasetSpec(episodes=str(episodes))
    path = write_known_episode(episodes, "ep")
    cache = EpisodeCache(cache_dir)
    first = cache.load(path, spec)
    again = cache.load(path, spec)
    assert cache.decoded == 1 and isinstance(again["obs/joint_pos"], np.memmap)
    np.testing.assert_array_equal(first["obs/joint_pos"], again["obs/joint_pos"])
    path.unlink()
    write_known_episode(episodes, "ep", offset=0.5)  # same name, other content
    changed = cache.load(path, spec)
    assert cache.decoded == 2 and changed["obs/joint_pos"][0, 0] == 0.5
    assert cache.load(path, DatasetSpec(episodes=str(episodes), obs_keys=("ee_pos",))).keys() == {
        "stamps",
        "action",
        "obs/ee_pos",
    }
    assert cache.decoded == 3  # another spec, another entry
    assert not list(cache_dir.glob(".*")), "no temporary entry is left behind"


def test_datasets_split_by_episode_and_window_with_padding(tmp_path):
    episodes = tmp_path / "episodes"
    episodes.mkdir()
    for i in range(5):
        write_known_episode(episodes, f"ep{i}", offset=i)
    spec = DatasetSpec(episodes=str(episodes), obs_keys=("joint_pos", "ee_pos"), history=3, horizon=4, val_fraction=0.4)
    train, val, stats = build_datasets(spec, tmp_path / "cache")
    assert len(train.episodes) == 3 and len(val.episodes) == 2
    assert len(train) == 3 * STEPS and len(val) == 2 * STEPS
    train_first = {float(e["obs/joint_pos"][0, 0]) for e in train.episodes}
    assert train_first.isdisjoint({float(e["obs/joint_pos"][0, 0]) for e in val.episodes})
    sample = train[0]  # step 0 of the first episode: the history repeats the first observation
    assert sample["obs/joint_pos"].shape == (3, 7) and sample["action"].shape == (4, 7)
    raw = stats.denormalize("obs/joint_pos", sample["obs/joint_pos"].numpy())
    np.testing.assert_allclose(raw[:, 0], [raw[0, 0]] * 3, rtol=1e-5)
    last = train[STEPS - 1]  # the last step: the future repeats the last action
    np.testing.assert_allclose(stats.denormalize("action", last["action"].numpy())[:, 0], [STEPS - 1] * 4, rtol=1e-5)
    all_actions = np.concatenate([e["action"] for e in train.episodes])
    np.testing.assert_allclose(stats["action"].mean, all_actions.mean(0), rtol=1e-6)


def test_a_batch_holds_the_windows_of_its_samples_and_the_actions_answering_each_step(tmp_path):
    episodes = tmp_path / "episodes"
    episodes.mkdir()
    for i in range(3):
        write_known_episode(episodes, f"ep{i}", offset=10 * i)
    spec = DatasetSpec(episodes=str(episodes), obs_keys=("joint_pos", "ee_pos"), history=4, horizon=2, val_fraction=0)
    train, _, stats = build_datasets(spec, tmp_path / "cache")
    picks = [0, 5, STEPS - 1, STEPS, 2 * STEPS + 7]
    batch = train.__getitems__(picks)
    assert batch["obs/joint_pos"].shape == (5, 4, 7) and batch["window_action"].shape == (5, 4, 7)
    for row, i in enumerate(picks):
        episode, step = divmod(i, STEPS)
        past = np.clip(np.arange(step - 3, step + 1), 0, STEPS - 1)
        ee = stats.denormalize("obs/ee_pos", batch["obs/ee_pos"][row].numpy())[:, 0]
        np.testing.assert_allclose(ee, past, atol=1e-5)  # the TCP x of a step is its number
        answered = stats.denormalize("action", batch["window_action"][row].numpy())[:, 0]
        np.testing.assert_allclose(answered, past, atol=1e-5)  # each observation with the action that answered it
        future = stats.denormalize("action", batch["action"][row].numpy())[:, 0]
        np.testing.assert_allclose(future, np.minimum([step, step + 1], STEPS - 1), atol=1e-5)
        joints = stats.denormalize("obs/joint_pos", batch["obs/joint_pos"][row].numpy())
        assert joints[-1, 0] == pytest.approx(train.episodes[episode]["obs/joint_pos"][step, 0], abs=1e-4)


def test_image_batches_are_read_from_the_cache_files(tmp_path):
    episodes = tmp_path / "episodes"
    for i in range(2):
        write_synthetic_episode(episodes, f"cam{i}", SyntheticSpec(duration_s=1.0, image_size=64, camera_hz=20), seed=i)
    spec = DatasetSpec(
        episodes=str(episodes), obs_keys=("joint_pos",), cameras=("agentview",), image_size=32, history=2,
        val_fraction=0,
    )  # fmt: skip
    train, _, _ = build_datasets(spec, tmp_path / "cache")
    cached = [np.asarray(e["image/agentview"]) for e in train.episodes]
    n = len(cached[0])
    batch = train.__getitems__([0, 3, n + 1])
    images = batch["image/agentview"].numpy()
    assert images.shape == (3, 2, 3, 32, 32) and images.dtype == np.uint8
    np.testing.assert_array_equal(images[0], cached[0][[0, 0]].transpose(0, 3, 1, 2))  # padded with the first frame
    np.testing.assert_array_equal(images[1], cached[0][[2, 3]].transpose(0, 3, 1, 2))
    np.testing.assert_array_equal(images[2], cached[1][[0, 1]].transpose(0, 3, 1, 2))
    workers = torch.utils.data.DataLoader(train, batch_size=4, num_workers=2, collate_fn=batched)
    first = next(iter(workers))  # each worker opens the files itself
    np.testing.assert_array_equal(first["image/agentview"].numpy(), train.__getitems__([0, 1, 2, 3])["image/agentview"])


def test_images_are_decoded_at_the_control_steps_and_resized(tmp_path):
    path = write_synthetic_episode(tmp_path, "cam", SyntheticSpec(duration_s=1.0, image_size=64, camera_hz=10))
    arrays = align_episode(
        path, DatasetSpec(episodes=str(tmp_path), obs_keys=("joint_pos",), cameras=("agentview",), image_size=32)
    )
    images = arrays["image/agentview"]
    assert images.shape == (len(arrays["action"]), 32, 32, 3) and images.dtype == np.uint8 and images.std() > 0


def test_no_matching_episode_is_a_clear_error(tmp_path):
    write_known_episode(tmp_path, "ep")
    with pytest.raises(DatasetError, match="no episode of"):
        build_datasets(DatasetSpec(episodes=str(tmp_path), where="task_id = 'kitchen'"), tmp_path / "cache")


def test_augmentations_keep_shape_share_parameters_across_history_and_change_the_images():
    import torch

    from roboreel.learn.data.augment import AugmentConfig, augment, random_erase

    g = torch.Generator().manual_seed(0)
    frame = torch.randint(0, 256, (4, 1, 3, 32, 32), dtype=torch.uint8, generator=g)
    images = frame.repeat(1, 2, 1, 1, 1)  # two identical history frames per sample
    out = augment(images, AugmentConfig(), generator=g)
    assert out.shape == images.shape and out.dtype == torch.uint8
    assert torch.equal(out[:, 0], out[:, 1]), "a sample's frames share their shift, jitter and erasing"
    assert not torch.equal(out, images)
    erased = random_erase(torch.zeros(50, 1, 3, 40, 40), AugmentConfig(erase_p=1.0), generator=g)
    fractions = (erased[:, 0].abs().sum(1) > 0).float().mean(dim=(1, 2))
    assert ((fractions > 0.01) & (fractions <= 0.06)).all()  # scale (0.02, 0.05) of the image, rounding aside
    shifted = augment(images, AugmentConfig(jitter=0, erase_p=0), generator=g)
    assert not torch.equal(shifted, images)
    assert float(shifted.float().mean()) == pytest.approx(float(images.float().mean()), rel=0.05)


def test_episodes_of_scenes_with_other_objects_are_refused_where_objects_fill_the_observation(tmp_path):
    """LIBERO-Object's tasks each have seven objects, a different seven: the `objects` vector has the same size in
    both and would mean other objects, so a dataset mixing them is refused, naming both files."""
    from roboreel.cli.main import main as reel

    folders = []
    for i, task in enumerate(("libero_object/pick_up_the_alphabet_soup_and_place_it_in_the_basket",
                              "libero_object/pick_up_the_milk_and_place_it_in_the_basket")):  # fmt: skip
        out = tmp_path / f"task-{i}"
        argv = ["record", "--task", task, "--device", "scripted", "--episodes", "1", "--max-steps", "5"]
        assert reel([*argv, "--out", str(out)]) == 0
        folders.append(str(out))
    spec = DatasetSpec(episodes=tuple(folders), where="", obs_keys=("gripper", "objects"), val_fraction=0.0)
    with pytest.raises(DatasetError, match=r"scenes of other objects .* train on one scene's episodes") as refused:
        build_datasets(spec, tmp_path / "cache")
    assert all(folder in str(refused.value) for folder in folders)
    one = DatasetSpec(episodes=tuple(folders), where="", obs_keys=("gripper", "ee_pos"), val_fraction=0.0)
    assert len(build_datasets(one, tmp_path / "cache")[0].episodes) == 2, "without per-object keys they mix"


def test_statistics_a_run_starts_from_give_a_value_that_never_moved_the_spread_it_has_now():
    """A stage of a lifelong run starts from the last stage's model and its statistics. A value that never moved in
    the earlier data (the stove's knob before a task turns it) has its std at the floor: the new data's spread
    replaces it, the mean stays (so the old data reads as before), and the other values keep theirs."""
    from roboreel.learn.data.dataset import STD_FLOOR, KeyStats, Stats

    old = Stats({"obs/knob": KeyStats(np.array([0.0, 2.0]), np.array([STD_FLOOR, 0.5]), np.zeros(2), np.ones(2)),
                 "action": KeyStats(np.zeros(1), np.array([STD_FLOOR]), -np.ones(1), np.ones(1))})  # fmt: skip
    new = Stats({"obs/knob": KeyStats(np.array([0.7, 2.5]), np.array([0.3, 0.9]), np.zeros(2), np.ones(2)),
                 "action": KeyStats(np.zeros(1), np.array([0.2]), -np.ones(1), np.ones(1))})  # fmt: skip
    widened = old.widened(new)
    np.testing.assert_array_equal(widened["obs/knob"].std, [0.3, 0.5])
    np.testing.assert_array_equal(widened["obs/knob"].mean, [0.0, 2.0])
    assert abs(widened.normalize("obs/knob", np.array([0.75, 2.0]))[0]) < 3, "not blown up by the floor"
    assert widened.normalize("obs/knob", np.array([0.0, 2.0])).tolist() == [0.0, 0.0], "old inputs read as before"
    np.testing.assert_array_equal(widened["action"].std, old["action"].std)  # actions scale by their range anyway
