# LOTUS (`reel lifelong --algo lotus|lotus_frozen`): BUDS's skills as a growing library (learn/lifelong/library.py)
# under one meta-controller told the task by its instruction. `reel lifelong` segments each stage's new
# demonstrations with discovery: below (BUDS's temporal agglomeration and mid-level cut), puts the segments into the
# library's skills, writes them as each episode's skills sidecar and sets data.skills, model.open_skills (K_l) and
# model.train_skills (the skills that got new segments) for the stage.
data:
  episodes: demos
  where: "outcome = 'success'"
  obs_keys: [gripper, ee_pos, ee_quat, objects, objects_rel, articulations]
  history: 10
  horizon: 1
  control_hz: 20.0
  val_fraction: 0.0
  skills: expert
  subgoal_horizon: 30
discovery:  # learn/skills/config.py: the segments; max_skills caps the base stage's K0 sweep and each stage's new
  features: lowdim
  obs_keys: [gripper, objects_near, articulations]
  near: 0.05
  segmenter: agglomerative
  leaf: 10
  min_length: 35
  max_skills: 8
  seed: 0
language:
  encoder: hashing
  features: 256
algo: lotus
model:  # learn/algos/lotus/config.py (BUDS's, with K_max slots)
  max_skills: 32  # LIBERO-Goal's library grew to 22 skills over five stages at join_threshold 0.2
  head: gmm
  modes: 5
  rnn_hidden: 256
  rnn_layers: 1
  hidden: []
  gmm_acting: sample
  goal_hidden: [64]
  goal_latent: 32
  input_noise: 0.1
  meta_hidden: [256, 256]
  meta_latent: 16
  kl_weight: 0.01
  meta_every: 5
optim:
  lr: 0.001
  weight_decay: 0.0
  batch_size: 100
  grad_clip: 10.0
log_every: 50
