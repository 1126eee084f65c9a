"""The BC-RNN policy node answers quickly without acting otherwise: one LSTM step for every window in flight
(``LSTMStep``) against ``nn.LSTM``, the streaming actor of the recipe's full-size network against re-running the
window from each episode's start on, with and without its recurrent products prepared ahead, and the policy node
asking for that preparation once each answer is out."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from torch import nn

from roboreel.control.policy import ConstantPolicy, Decision
from roboreel.control.rollouts import RobotSetup, Rollouts
from roboreel.learn.algos.bc.actor import WindowActor
from roboreel.learn.algos.bc_rnn.actor import StreamingActor
from roboreel.learn.algos.bc_rnn.lstm_step import LSTMStep
from roboreel.learn.checkpoint import Checkpoint
from roboreel.learn.config import TrainConfig
from roboreel.learn.data.dataset import Stats
from roboreel.learn.registry import Shapes, get_algorithm
from roboreel.learn.robot_policy import ActorPolicy

ROOT = Path(__file__).resolve().parents[1]
#: The recipe's observations for a scene of three objects, and the action (6 ee_delta values and the gripper).
LOW_DIMS = {"gripper": 2, "ee_pos": 3, "ee_quat": 4, "objects": 21, "objects_rel": 9}
ACTION_DIM = 7


@pytest.mark.parametrize("layers", [1, 3])
def test_one_lstm_step_of_many_states_fed_one_input_is_nn_lstms_step(layers):
    torch.manual_seed(0)
    lstm = nn.LSTM(11, 24, layers, batch_first=True).eval()
    x, h, c = torch.randn(1, 11), torch.randn(layers, 5, 24), torch.randn(layers, 5, 24)
    with torch.no_grad():
        out, (h_expected, c_expected) = lstm(x[None].expand(5, 1, -1), (h, c))
    step = LSTMStep(lstm)
    for recurrent in (None, step.recurrent(h)):  # computed in the step, or ahead of its input
        h_now, c_now = h.clone(), c.clone()
        top = step(x, h_now, c_now, recurrent)  # the states are stepped in place
        torch.testing.assert_close(top, out[:, 0], atol=1e-6, rtol=0)
        torch.testing.assert_close(h_now, h_expected, atol=1e-6, rtol=0)
        torch.testing.assert_close(c_now, c_expected, atol=1e-6, rtol=0)
    with pytest.raises(ValueError, match="no projection"):
        LSTMStep(nn.LSTM(4, 8, proj_size=2))


def _recipe_checkpoint(rng: np.random.Generator) -> Checkpoint:
    """``bc_rnn_lowdim_robomimic.yaml``'s network (2 x 400 LSTM, history 10, GMM head taking the mode), untrained,
    with statistics of observations drawn like ``_frame``'s: acting computes the same whatever the weights."""
    config = TrainConfig.load(ROOT / "learn/configs/bc_rnn_lowdim_robomimic.yaml", ["data=unused"])
    shapes = Shapes(low_dims=LOW_DIMS, cameras=(), action_dim=ACTION_DIM)
    torch.manual_seed(0)
    model = get_algorithm(config.algo).build(config, shapes).eval()
    episode = {f"obs/{k}": rng.normal(0.3, 0.2, size=(50, d)) for k, d in LOW_DIMS.items()}
    episode["action"] = rng.uniform(-1, 1, size=(50, ACTION_DIM))
    return Checkpoint(config.algo, model, config, Stats.of([episode]), 0, shapes)


def _frame(rng: np.random.Generator) -> dict[str, np.ndarray]:
    return {f"obs/{k}": rng.normal(0.3, 0.2, size=d) for k, d in LOW_DIMS.items()}


@pytest.mark.parametrize("prepared", [False, True], ids=["acting-alone", "prepared-ahead"])
def test_the_recipes_bc_rnn_streams_exactly_what_its_window_computes_from_each_episodes_start(prepared):
    rng = np.random.default_rng(0)
    checkpoint = _recipe_checkpoint(rng)
    rnn = checkpoint.model.rnn
    assert (rnn.num_layers, rnn.hidden_size, checkpoint.config.data.history) == (2, 400, 10)
    assert checkpoint.config.model.head == "gmm" and checkpoint.config.model.gmm_acting == "mode"
    streaming, window = StreamingActor(checkpoint), WindowActor(checkpoint)
    # 25 steps: the padded windows of the start, then full ones; the next episode begins with the ring half way round
    for length in (25, 13):
        streaming.reset()
        window.reset()
        for step in range(length):
            frame = _frame(rng)
            np.testing.assert_allclose(
                streaming.act(frame).action, window.act(frame).action, atol=1e-6, rtol=0, err_msg=f"step {step}"
            )
            if prepared:  # as the policy node does once its answer is out (also after an episode's last step)
                streaming.prepare_next()


class _CountingActor(StreamingActor):
    def __init__(self, checkpoint) -> None:
        super().__init__(checkpoint)
        self.prepared = 0

    def prepare_next(self) -> None:
        self.prepared += 1
        super().prepare_next()


def test_an_actor_policy_passes_the_request_to_prepare_on_to_an_actor_that_can():
    rng = np.random.default_rng(1)
    checkpoint = _recipe_checkpoint(rng)
    actor = _CountingActor(checkpoint)
    ActorPolicy(actor).prepare_next()
    assert actor.prepared == 1
    ActorPolicy(WindowActor(checkpoint)).prepare_next()  # an actor with nothing to prepare is not asked


class _Preparing:
    """The zero policy, counting its answers; each ``prepare_next`` notes how many the node had published by then."""

    def __init__(self) -> None:
        self.inner, self.acted, self.prepared = ConstantPolicy(), 0, []
        self.node = None

    def reset(self, language: str = "") -> None:
        pass

    def act(self, observation) -> Decision:
        self.acted += 1
        return self.inner.act(observation)

    def prepare_next(self) -> None:
        self.prepared.append((self.acted, self.node.stats.answered))


def test_the_policy_node_asks_a_policy_to_prepare_once_each_answer_is_published(tmp_path):
    policy = _Preparing()
    with Rollouts(RobotSetup("pick_place_cube"), policy) as rollouts:
        policy.node = rollouts.policy_node
        rollouts.run(tmp_path, seed=0, max_steps=6)
    assert policy.acted >= 6
    assert policy.prepared == [(n, n) for n in range(1, policy.acted + 1)], "(acts, answers published) at each"
