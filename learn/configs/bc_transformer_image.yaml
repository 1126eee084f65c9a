# Image BC-Transformer with a GMM head: agentview + eye-in-hand at 84x84 (ResNet-18 trunk, spatial softmax),
# one token per modality per step, a learnable action token, 4 layers, 6 heads.
#   reel train --config learn/configs/bc_transformer_image.yaml --set data=DIR --set out=RUN
data:
  episodes: demos
  where: "outcome = 'success'"
  obs_keys: [joint_pos, gripper, ee_pos, ee_quat]
  cameras: [agentview, eye_in_hand]
  image_size: 84
  history: 10
  horizon: 1
  control_hz: 20.0
algo: bc_transformer
model:  # bc_transformer's settings (learn/algos/bc_transformer/config.py)
  head: gmm
  modes: 5
  d_model: 384
  layers: 4
  heads: 6
  ffn: 1024
  hidden: [1024, 1024]
  pe_base: 10.0
  image_features: 64
optim:
  lr: 0.0001
  weight_decay: 0.01
  steps: 20000
  warmup_steps: 500
  batch_size: 16
  grad_clip: 10.0
out: runs/bc_transformer_image
checkpoint_every: 2000
log_every: 50
