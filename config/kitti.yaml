# Defaults for KITTI odometry / raw bags made by `brightvo convert kitti`.
# One file for both front doors: `ros2 run brightvo_ros vo_node --ros-args --params-file` and
# `brightvo run --config`. Every parameter is listed in brightvo_core/config.py.
vo_node:
  ros__parameters:
    topics:
      image: /kitti/camera_gray_left/image_raw
      camera_info: /kitti/camera_gray_left/camera_info
      imu: /kitti/oxts/imu
      gnss: /kitti/oxts/gps/fix
      ground_truth: /ground_truth/odom
    frames:
      odom_frame: odom
      base_frame: base_link
    evaluation:
      # KITTI's own metric is t_rel / r_rel; ATE after SE(3) alignment is reported beside it.
      alignment: se3
      rpe_delta: 1
      rpe_unit: frames
      max_time_difference_s: 0.01
