# Low-dimensional BC-RNN with a GMM head (robomimic's recipe): gripper, TCP and object poses, objects from the TCP,
# a history of 10 steps, 5 mixture modes, acting with the most likely mode. No joint positions (robomimic's low-dim
# observations have none either): with them, 84% of 50 held-out rollouts on pick_place_cube; without, 90%. On 50
# demonstrations recorded at --speed 4: 90.0% (pick_place_cube), 83.3% (stack_blocks), experiments/results/bc_lowdim.md.
# Checkpoints are chosen by selection rollouts (rollout: below, learn/selection.py); for scripted experts record with
# DART noise (reel record --perturb-*), which took the small recipe from 38% to 97% on pick_place_cube.
#   reel train --config learn/configs/bc_rnn_lowdim.yaml --set data=DIR --set out=RUN
data:
  episodes: demos
  where: "outcome = 'success'"
  obs_keys: [gripper, ee_pos, ee_quat, objects, objects_rel]
  history: 10
  horizon: 1
  control_hz: 20.0
  val_fraction: 0.1
algo: bc_rnn
model:  # bc_rnn's settings (learn/algos/bc_rnn/config.py)
  head: gmm
  modes: 5
  rnn_hidden: 400
  rnn_layers: 2
  hidden: []
  gmm_acting: mode
  sequence_loss: false
rollout:  # the checkpoint it acts with is chosen by success in rollouts, not by loss (learn/selection.py)
  every: 1000
  start: 2000
  episodes: 20
optim:
  lr: 0.001
  weight_decay: 0.0
  steps: 10000
  batch_size: 100
  grad_clip: 10.0
out: runs/bc_rnn_lowdim
checkpoint_every: 2000
log_every: 50
