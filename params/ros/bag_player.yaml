# bag_player (src/exact_ros/exact_ros/nodes/bag_player.py): play a recorded episode, then exit.
#   ros2 run exact_ros bag_player --ros-args --params-file params/ros/bag_player.yaml -p bag:=bags/reach
# Every parameter of the node is listed here (a test checks it); all are read-only; units in brackets.
bag_player:
  ros__parameters:
    bag: ''                           # the bag folder (required)
    rate: 1.0                         # speed factor (2.0: twice as fast)
    topics: []                        # [] = every topic of the bag
    timing: log                       # log (receive times) | stamp (header stamps)
    loop: false                       # start over at the end until stopped
    publish_clock: false              # /clock on the recorded timeline (for use_sim_time nodes)
    clock_rate_hz: 20.0               # [Hz] /clock updates between messages
    wait_for_subscribers: 0           # subscribers every played topic needs before playback starts
    wait_timeout_s: 10.0              # [s] then exit with code 1
    qos_depth: 100                    # reliable publishers' history depth
