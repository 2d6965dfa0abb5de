# Small ACT policy for two CPU cores: trains a reach policy (8 episodes x ~180 steps) in minutes.
# Same structure as paper.yaml (Table II's KL weight and chunk kept), smaller images, widths and depths.
# Every field is documented in exact/policy/config.py (PolicyConfig); units in brackets.
# Five decisions beyond the paper (all off in paper.yaml): valve actions are learned as the effective lever
# past the valves' dead zones, the operator's pauses are left out of training, the loss is L2 (the mean of
# the demonstrated actions) instead of L1, the ensembling weighs the newest chunk more (m = -0.2 instead of
# 0.01), and three trainings run averaged (members: 3); see the README's policy section for what each does.

# --- inputs and outputs ---
image_streams: [camera]    # reach; dig_dump and dig_dump_return: [camera, dig, dump]
image_height: 96           # [px] 480x640 images area-resized to 96x128 (3x4 = 12 tokens per stream)
image_width: 128           # [px]
action_mode: valve         # valve [counts] or joint [rad]
state_dim: 4               # swing, boom, stick, bucket positions [rad]
tip_input: false           # also feed the bucket tip position from forward kinematics (exact/policy/features.py)
action_dim: 4
chunk_size: 30             # as Table II
valve_dead_zone: [0.22, 0.15, 0.18, 0.20]  # realistic plant: ValveMap.probe onsets (exact/policy/normalize.py); joint tasks drop it
drop_pauses: true          # train without the operator's pauses (exact/policy/config.py)
final_hold_keep: null      # steps of the final hold kept (null: all); tried 5 on reach: 13/20 vs 12/20, not kept
augment_shift: 0           # [px] random image shift while training: tried 4, worse on reach (README)
augment_state_noise: 0.0   # joint-input noise while training [normalised]: tried 0.1, worse on reach

# --- transformer ---
hidden_dim: 128
num_heads: 4
ff_dim: 512
encoder_layers: 2
decoder_layers: 1
dropout: 0.1
pre_norm: false
activation: relu

# --- CVAE and loss ---
use_vae: true
cvae_encoder_layers: 2
latent_dim: 32
kl_weight: 10.0            # as Table II
action_loss: l2            # mean, not ACT's median (L1): the operator feathers the levers (README, policy)

# --- backbone: ResNet-18 layout at quarter width (16-32-64-128) ---
backbone_base_width: 16
backbone_blocks: [2, 2, 2, 2]
backbone_norm: group
norm_groups: 8
backbone_weights: null

# --- optimisation (AdamW) ---
lr: 1.0e-4                 # 10x the paper's: far fewer steps
backbone_lr: null
weight_decay: 1.0e-4
batch_size: 16
training_steps: 3000
grad_clip_norm: 10.0
seed: 0
members: 3                 # trainings averaged at inference (exact train writes RUN/member_0..2): reach 46-50/50 vs one

# --- inference ---
temporal_ensemble_m: -0.2   # w_i = exp(-m i), i = 0 oldest: the newest weighs more (ACT: 0.01; README, policy)
temporal_ensemble_mode: ensemble
device: cpu
inference_autocast: auto   # bf16 only on a CPU/GPU with native bf16 where it times faster, else fp32 (6x slower emulated)
channels_last: false
