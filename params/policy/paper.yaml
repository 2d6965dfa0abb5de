# ACT policy as in the ExACT paper (Table II) with the sizes of the published ACT.
# Load with exact.policy.config.load_policy_config('params/policy/paper.yaml'). Every field is documented
# in exact/policy/config.py (PolicyConfig); units in brackets.

# --- inputs and outputs ---
# Image streams in token order: camera (front RGB), dig, dump (elevation maps of the dig and dump zones).
# reach: [camera]; dig_dump and dig_dump_return: [camera, dig, dump].
image_streams: [camera]
image_height: 480          # [px] paper input size 480x640x3 (300 tokens per stream)
image_width: 640           # [px]
action_mode: valve         # valve: actions are valve commands [counts] (reach, dig_dump); joint: joint targets [rad] (dig_dump_return)
state_dim: 4               # swing, boom, stick, bucket positions [rad]
tip_input: false           # also feed the bucket tip position from forward kinematics (exact/policy/features.py)
action_dim: 4              # one action per joint
chunk_size: 30             # Table II: 30 steps = 3 s at 10 Hz
valve_dead_zone: null      # null: raw valve counts, as the paper
drop_pauses: false          # true: train without the operator's pauses (exact/policy/config.py)
final_hold_keep: null       # null: the whole final hold, as the paper
augment_shift: 0            # no training-time augmentation in the paper
augment_state_noise: 0.0

# --- transformer (ACT sizes) ---
hidden_dim: 512            # token width
num_heads: 8
ff_dim: 3200               # feed-forward width
encoder_layers: 4          # observation encoder
decoder_layers: 1          # the published ACT builds 7 but only the first feeds the head: 1 is that computation
dropout: 0.1
pre_norm: false            # post-norm, as DETR/ACT
activation: relu

# --- CVAE and loss ---
use_vae: true
cvae_encoder_layers: 4
latent_dim: 32             # size of z
kl_weight: 10.0            # Table II
action_loss: l1             # ACT and the paper; cpu.yaml uses l2 (exact/policy/config.py)

# --- backbone: standard ResNet-18 widths (64-128-256-512), trained from scratch ---
backbone_base_width: 64
backbone_blocks: [2, 2, 2, 2]
backbone_norm: group       # no pretrained weights here; GroupNorm trains from scratch with batch 8
norm_groups: 32
backbone_weights: null     # or a LOCAL torchvision-style resnet18 state-dict file (never downloaded)

# --- optimisation (AdamW) ---
lr: 1.0e-5                 # Table II
backbone_lr: null          # null: same as lr (ACT uses 1e-5 for both)
weight_decay: 1.0e-4
batch_size: 8
training_steps: 30000      # Table II
grad_clip_norm: 0.0        # 0: no clipping (as ACT)
seed: 0
members: 1                 # one training, as the paper

# --- inference ---
temporal_ensemble_m: 0.01  # w_i = exp(-m i), i = 0 oldest
temporal_ensemble_mode: ensemble
device: cpu
inference_autocast: auto   # bf16 only on a CPU/GPU with native bf16 where it times faster, else fp32 (6x slower emulated)
channels_last: true
