# Defaults for KITTI odometry bags made by `brightvo convert kitti` (no IMU: camera only).
# One file for both front doors: `ros2 run brightvo_ros vo_node --ros-args --params-file` and
# `brightvo run --config`. Every parameter is listed in brightvo_core/config.py.
vo_node:
  ros__parameters:
    topics:
      # what `brightvo convert kitti` writes
      image: /camera/image_raw
      camera_info: /camera/camera_info
      right_image: /camera/right/image_raw
      right_camera_info: /camera/right/camera_info
      imu: /imu/data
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
