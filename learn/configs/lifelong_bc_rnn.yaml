# The flat policy of the lifelong baselines (`reel lifelong --algo er|sequential`): the shipped low-dim BC-RNN
# recipe, told the task by its instruction (one policy for every task of the suite). `reel lifelong` sets the data
# (each stage's demonstrations, and ER's replay buffer), the steps, the run folder and where it starts from.
data:
  episodes: demos
  where: "outcome = 'success'"
  obs_keys: [gripper, ee_pos, ee_quat, objects, objects_rel, articulations]
  history: 10
  horizon: 1
  control_hz: 20.0
  val_fraction: 0.0
language:
  encoder: hashing
  features: 256
algo: bc_rnn
model:  # learn/algos/bc_rnn/config.py
  head: gmm
  modes: 5
  rnn_hidden: 256
  rnn_layers: 1
  hidden: []
  gmm_acting: sample
optim:
  lr: 0.001
  weight_decay: 0.0
  batch_size: 100
  grad_clip: 10.0
log_every: 50
