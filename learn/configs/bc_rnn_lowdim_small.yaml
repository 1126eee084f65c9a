# Low-dimensional BC-RNN for the data sets a person records in an afternoon (tens of demonstrations) and for
# `make demo`: the observations, head and schedule of bc_rnn_lowdim.yaml, with one LSTM layer of 256 instead of two of
# 400 and 6,000 steps instead of 10,000 (33 ms a step on one core against 201 ms). The robomimic-size network overfits
# small data sets: on 30 demonstrations of pick_place_cube its validation NLL climbs to thousands and it succeeds on
# 25% (2,000 steps) to 35% (10,000 steps) of 20 rollouts; this one's validation NLL stays flat. Measured on
# pick_place_cube, scripted demonstrations, 20 rollouts per evaluation seed (experiments/results/bc_rnn_small_data.md):
# 50 demonstrations, 90% / 90% / 85% on seeds 0-2 (88.3% of 60); at 4,000 steps 81.7%; 30 demonstrations, 63%.
# With the checkpoint chosen by selection rollouts (below) on 50 DART-perturbed lock-step demonstrations (reel record
# --perturb-position 0.003 --perturb-rotation 0.01 --perturb-correlation 0.5), 150 held-out rollouts each:
# pick_place_cube 97.3%, stack_blocks 94.0%; the same seeds recorded clean, 38.0% (experiments/results/bc_lowdim.md).
#   reel train --config learn/configs/bc_rnn_lowdim_small.yaml --set data=DIR --set out=RUN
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
out: runs/bc_rnn_lowdim_small
checkpoint_every: 1000
log_every: 50
