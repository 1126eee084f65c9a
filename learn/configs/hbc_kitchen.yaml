# HBC (robomimic's hierarchical BC) on the kitchen task with the segments given: the scripted expert's phases
# (data.skills: expert), or a discovery run's (data.skills: <run id> from `reel discover`). The low level is the shipped
# low-dim BC-RNN recipe (one LSTM of 256, GMM head) with the subgoal beside each step; the planner picks the skill and
# the subgoal (the state 30 steps on within the segment) from the current observation, at 4 Hz.
#   reel train --config learn/configs/hbc_kitchen.yaml --set data=DEMOS --set out=RUN
data:
  episodes: demos
  where: "outcome = 'success'"
  # articulations: the stove knob's angle (without it the knob is turned past where the expert stops, and turning
  # it off again is blind)
  obs_keys: [gripper, ee_pos, ee_quat, objects, objects_rel, articulations]
  history: 10
  horizon: 1
  control_hz: 20.0
  val_fraction: 0.1
  skills: expert
  subgoal_horizon: 30
algo: hbc
model:  # hbc's settings (learn/algos/hbc/config.py)
  head: gmm
  modes: 5
  rnn_hidden: 256
  rnn_layers: 1
  hidden: []
  # sample: the component drawn by its weight. Taking the most likely one, the hand holding the butter over the pot
  # never lets go (the release is the less likely mode at every step of a state that then stays the same): 0 of 6
  # rollouts of BUDS at step 15,000 against 1 of 6 sampling (experiments/results/buds_kitchen.md)
  gmm_acting: sample
  planner_hidden: [256, 256]
  meta_every: 5
  subgoal_noise: 0.1
rollout:  # checkpoints chosen by success in kitchen rollouts (about 1,050 steps for the expert)
  every: 5000
  start: 5000
  episodes: 10
  max_steps: 1500
  task: kitchen
optim:
  lr: 0.001
  weight_decay: 0.0
  steps: 20000
  batch_size: 100
  grad_clip: 10.0
out: runs/hbc_kitchen
checkpoint_every: 1000
log_every: 50
