# Low-dimensional BC-RNN with a GMM head, the shipped recipe: gripper, TCP and object poses, objects from the TCP, a
# history of 10 steps, 5 mixture modes acting with the most likely one, one LSTM layer of 256, 6,000 steps, the
# checkpoint chosen by selection rollouts (rollout: below, learn/selection.py). On 50 DART-perturbed demonstrations
# recorded at the default speed (reel record --perturb-position 0.003 --perturb-rotation 0.01 --perturb-correlation 0.5),
# 150 held-out rollouts each: pick_place_cube 97.3%, stack_blocks 94.0% (experiments/results/bc_lowdim.md); the same
# seeds recorded clean, 38.0%. It also serves the data sets a person records in an afternoon and `make demo` (30
# demonstrations): robomimic's 2 x 400 network (bc_rnn_lowdim_robomimic.yaml) overfits them, and on 50 demonstrations
# of stack_blocks it reaches 59.3%.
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
  rnn_hidden: 256
  rnn_layers: 1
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
  steps: 6000
  batch_size: 100
  grad_clip: 10.0
out: runs/bc_rnn_lowdim
checkpoint_every: 1000
log_every: 50
