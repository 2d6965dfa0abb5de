"""ExACT core: what the ROS nodes stream in and out, ROS-free (this package never imports rclpy).

- ``rawbag``: bags as raw CDR messages (header stamps read from the bytes) and the player's timeline.
- ``recording``: a bag writer that survives SIGKILL (closed MCAP chunks flushed every period) and
  ``recover_bag``, which turns an unfinished recording into a normal bag (``python -m exact.io.recording``).
- ``replay``: the sensor frames of a recorded episode, step by step (the simulated excavator's replay mode).
- ``simulated``: the simulated excavator behind its interfaces: commands in, measurements and sensor frames out.
- ``cropper``: LiDAR point clouds -> dig/dump elevation images, with the LiDAR pose from the swing joint.
- ``images``: the policy's image preprocessing (resize to the model's size), without torch.
"""
