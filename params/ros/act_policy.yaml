# act_policy (src/exact_ros/exact_ros/nodes/act_policy.py): ACT inference + temporal ensembling at 10 Hz.
#   ros2 run exact_ros act_policy --ros-args --params-file params/ros/act_policy.yaml -p checkpoint:=runs/reach/best.pt
act_policy:
  ros__parameters:
    checkpoint: ''                    # policy checkpoint, run or exact export directory (required); several, comma-separated: averaged
    rate_hz: 10.0                     # [Hz] control rate (the data's rate)
    execution: ''                     # ensemble:m=M | off | horizon:h=H[,m=M] (as exact eval); '' = the checkpoint's
    max_age_joints: 0.15              # [s] older joint states -> hold action (neutral / hold position)
    max_age_images: 0.15              # [s] older images -> hold action
    guard_rate_hz: 50.0               # [Hz] input-age checks between steps: a dropout -> hold action at once
    threads: 1                        # CPU threads for inference (torch and onnxruntime)
    backend: torch                    # torch (eager, the reference) | onnxruntime (an exact export directory, or a
                                      # checkpoint exported in memory at start)
    autocast: auto                    # torch numerics: auto (bf16 only on native bf16 hardware that times faster) | none | bfloat16
    machine_model: ''                 # fitted valve model YAML of the machine (exact model fit / exact pretest): valve
                                      # commands decoded for it; '' = the training plant's dead zones
    device: cpu                       # torch device: cpu | cuda | cuda:N (onnxruntime runs on the CPU)
    trigger: timer                    # timer (every 1/rate_hz) | joints (one step per joint state + its images)
    joints_topic: /excavator/joint_states
    camera_topic: /camera/front/preprocessed
    camera_compressed: false
    resize_images: false              # images of another size than the checkpoint's: refused (hold) | true: resized
    dig_topic: /elevation/dig
    dump_topic: /elevation/dump
    valve_topic: /excavator/valve_cmd
    target_topic: /excavator/joint_target
    chunk_topic: /exact/action_chunk
