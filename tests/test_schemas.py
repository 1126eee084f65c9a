"""Schemas: generated code is fresh, the registry is the one source of topic types, codecs round-trip."""

from __future__ import annotations

import numpy as np
import pytest

from roboreel.schemas import codec
from roboreel.schemas.codegen import main as codegen_main
from roboreel.schemas.episode_meta import EpisodeMetadata, EpisodeMetadataError
from roboreel.schemas.messages import MESSAGE_TYPES
from roboreel.schemas.registry import REGISTRY, TopicRegistry, TopicTypeError, UnknownTopicError, topic_matches


def test_committed_generated_code_is_fresh(capsys):
    assert codegen_main(["--check"]) == 0, capsys.readouterr().err


def test_own_types_live_in_package_roboreel():
    ours = {name for name in MESSAGE_TYPES if name.startswith("roboreel.")}
    required = {
        "EpisodeInfo",
        "EpisodeOutcome",
        "Action",
        "TeleopCommand",
        "SimState",
        "ObjectStates",
        "TaskStatus",
        "PolicyOutput",
        "SkillSegment",
    }
    assert {f"roboreel.{n}" for n in required} <= ours


def test_every_sample_topic_is_registered_with_its_type(samples):
    for topic, msg in samples.items():
        assert REGISTRY.type_name(topic) == msg.DESCRIPTOR.full_name, topic


def test_wrong_type_names_both_types():
    with pytest.raises(TopicTypeError) as err:
        REGISTRY.check("panda/joint_states", "roboreel.Action")
    assert "foxglove.JointStates" in str(err.value) and "roboreel.Action" in str(err.value)


def test_unknown_topic_is_a_clear_error():
    with pytest.raises(UnknownTopicError, match="not in the topic registry"):
        REGISTRY.type_name("panda/something_new")


def test_key_expression_wildcards():
    assert topic_matches("*/cameras/*/rgb", "panda/cameras/agentview/rgb")
    assert not topic_matches("*/cameras/*/rgb", "panda/cameras/agentview/rgb/compressed")
    assert topic_matches("panda/**", "panda/cameras/agentview/rgb/compressed")
    assert topic_matches("**/depth", "a/b/c/depth")
    assert not topic_matches("*/action", "a/b/action")


def test_registered_pattern_overrides_default():
    registry = TopicRegistry()
    registry.register("special/action", "roboreel.PolicyOutput")
    assert registry.type_name("special/action") == "roboreel.PolicyOutput"
    assert registry.type_name("panda/action") == "roboreel.Action"
    with pytest.raises(KeyError, match="unknown message type"):
        registry.register("x", "not.AType")


def test_tensor_round_trip_keeps_dtype_and_shape():
    for arr in (np.arange(12, dtype=np.float32).reshape(3, 4), np.array([1, 2], dtype=">i4"), np.zeros(0)):
        back = codec.array(codec.tensor(arr))
        assert back.shape == arr.shape
        np.testing.assert_array_equal(back, arr)
        assert back.dtype == arr.dtype.newbyteorder("<")


def test_timestamps_are_int_nanoseconds():
    ns = 1_700_000_000_123_456_789
    assert codec.to_ns(codec.timestamp(ns)) == ns


def test_metadata_round_trips_through_record_and_info():
    meta = EpisodeMetadata(
        episode_id="ep-1",
        task_id="t",
        language_instruction="pick it",
        source="teleop",
        operator="ana",
        seed=7,
        extra={"k": "v"},
    )
    assert EpisodeMetadata.from_record(meta.to_record()) == meta
    assert EpisodeMetadata.from_info(meta.to_info(), meta.outcome) == meta
    assert set(meta.to_record()) >= {
        "episode_id",
        "task_id",
        "language_instruction",
        "robot",
        "source",
        "operator",
        "outcome",
        "package_versions",
        "seed",
    }
    assert "mcap" in meta.package_versions


@pytest.mark.parametrize("bad", [{"source": "dream"}, {"outcome": "maybe"}, {"episode_id": ""}, {"episode_id": "a/b"}])
def test_metadata_rejects_values_outside_the_design(bad):
    with pytest.raises(EpisodeMetadataError):
        EpisodeMetadata(**{"episode_id": "ep", **bad})
