# Defaults for EuRoC MAV bags (cam0 + imu0 topics as the dataset's own ROS bags name them).
# The extrinsics must come from /tf_static or from the sequence's sensor.yaml (cam0 T_BS):
# set extrinsics.body_cam_* from it; body = the dataset's IMU frame.
vo_node:
  ros__parameters:
    topics:
      image: /cam0/image_raw
      camera_info: /cam0/camera_info
      right_image: /cam1/image_raw
      right_camera_info: /cam1/camera_info
      imu: /imu0
      ground_truth: /ground_truth/odom
    imu:
      # ADIS16448 as the EuRoC imu0/sensor.yaml gives it
      gyro_noise_rad_s_sqrthz: 1.6968e-4
      accel_noise_m_s2_sqrthz: 2.0e-3
      gyro_bias_walk_rad_s2_sqrthz: 1.9393e-5
      accel_bias_walk_m_s3_sqrthz: 3.0e-3
