# BUDS on the five-step kitchen task (stove on, pot on stove, butter in pot, pot to the serving area, stove off): the
# dissertation's settings for its Kitchen task. Discovery writes <episode>.skills-<run id>.mcap beside each episode
# (discovery: below, which `reel train` leaves alone); training reads them (data.skills: the run id it printed):
#   reel discover DEMOS --config learn/configs/buds_kitchen.yaml
#   reel train --config learn/configs/buds_kitchen.yaml --set data=DEMOS --set data.skills=RUN_ID --set out=RUN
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
discovery:  # learn/skills/config.py
  features: lowdim
  # the gripper, each object's log distance from the hand (learn/skills/derived.py) and the stove knob's angle: ARI
  # 0.79 against the expert's phases on 99 DART-perturbed demonstrations (change points on the same: 0.58); without
  # the knob 0.61, with the hand position and objects from the hand in place of the distances 0.49
  obs_keys: [gripper, objects_near, articulations]
  near: 0.05
  segmenter: agglomerative
  leaf: 10
  min_length: 35
  max_skills: 8
  skills: 0
  short_skill: 35
  gamma: 0.0
  seed: 0
algo: buds
model:  # buds' settings (learn/algos/buds/config.py): each skill's policy is the shipped low-dim BC-RNN recipe (one
  # LSTM of 256, GMM head) with omega beside each step; the meta-controller a conditional VAE at 4 Hz
  head: gmm
  modes: 5
  rnn_hidden: 256
  rnn_layers: 1
  hidden: []
  # sample: the component drawn by its weight. Taking the most likely one, the hand holding the butter over the pot
  # never lets go (the release is the less likely mode at every step of a state that then stays the same): 0 of 6
  # rollouts of BUDS at step 15,000 against 1 of 6 sampling (experiments/results/buds_kitchen.md)
  gmm_acting: sample
  goal_hidden: [64]
  goal_latent: 32
  input_noise: 0.1
  meta_hidden: [256, 256]
  meta_latent: 16
  kl_weight: 0.01
  meta_every: 5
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
out: runs/buds_kitchen
checkpoint_every: 1000
log_every: 50
