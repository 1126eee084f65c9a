# Low-dimensional BC-RNN at robomimic's size (two LSTM layers of 400, 10,000 steps), otherwise the observations, head
# and checkpoint selection of bc_rnn_lowdim.yaml. For data sets of the size robomimic trains it on (200 demonstrations
# per task); on 50 it overfits the harder task: 50 DART-perturbed default-speed demonstrations, 150 held-out rollouts,
# pick_place_cube 90.7%, stack_blocks 59.3% (its selection rollouts peak at step 5,000 and fall to 30-40% after
# 8,000; experiments/results/bc_lowdim.md). 201 ms a training step on one core here, against 33 ms for the shipped one.
#   reel train --config learn/configs/bc_rnn_lowdim_robomimic.yaml --set data=DIR --set out=RUN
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
out: runs/bc_rnn_lowdim_robomimic
checkpoint_every: 2000
log_every: 50
