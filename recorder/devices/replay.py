"""An earlier episode's actions as the operator: one recorded action per poll, then its outcome.

Replaying through the teleop path (rather than a separate tool) records the replay as a
new episode with everything a live one has, e.g. to re-render it with other cameras or
check that a change to the controller still reproduces it. The recorder sends the exact
recorded action (:meth:`ReplayDevice.next_action`); the TeleopCommand is the deflection
that maps to the same ``ee_delta`` step, so ``teleop/command`` agrees with what was sent.
"""

from __future__ import annotations

from collections.abc import Sequence

from roboreel.schemas.messages import Action

from .base import Button, Device, ExactAction, TeleopCommand, TeleopMapping, make_command

#: Recorded outcome -> the button that ends the replayed episode the same way.
_END_BUTTONS: dict[str, Button] = {
    "success": Button.SUCCESS,
    "failure": Button.FAILURE,
    "discarded": Button.DISCARD,
}


class ReplayDevice(Device):
    """Plays the ``roboreel.Action`` messages of ``topic`` in log-time order.

    The actions are read before the device is made, so a missing topic or a damaged file
    fails before a robot moves, and the file is not held open during the replay. Once they
    are exhausted every poll holds the end button: the recorded outcome's, or success
    when the episode recorded none.
    """

    name = "replay"
    argument = "EPISODE.mcap"

    def __init__(
        self, actions: Sequence[Action], outcome: str = "unknown", mapping: TeleopMapping | None = None
    ) -> None:
        """``actions`` and ``outcome`` as ``roboreel.replay.actions.recorded_actions`` reads them from an episode
        (the recorder may not import the replay package, ARCHITECTURE.md section 1)."""
        self.actions = list(actions)
        self.outcome = outcome
        self.end_button = _END_BUTTONS.get(self.outcome, Button.SUCCESS)
        self._mapping = mapping or TeleopMapping()
        self._step = -1  # index of the action the last poll opened

    def poll(self, now_ns: int) -> TeleopCommand:
        """Advances to the next recorded action; past the last one, holds the end button."""
        self._step += 1
        action = self._current()
        if action is None:
            return make_command(self.name, now_ns, [0.0] * 6, [self.end_button], self._last_gripper())
        axes = self._mapping.to_device(action.values) if action.space == "ee_delta" else [0.0] * 6
        return make_command(self.name, now_ns, axes, [], action.gripper)

    def next_action(self) -> ExactAction | None:
        """The recorded action for the step the last poll opened; None before the first poll and after the last."""
        action = self._current()
        if action is None:
            return None
        return ExactAction(action.space, tuple(action.values), action.gripper)

    def _current(self) -> Action | None:
        return self.actions[self._step] if 0 <= self._step < len(self.actions) else None

    def _last_gripper(self) -> float:
        """Keeps the gripper where the episode left it, so ending the replay does not drop what it holds."""
        return self.actions[-1].gripper if self.actions else -1.0
