# Defaults for EuRoC MAV data under the dataset's own topic names (/cam0/image_raw, /imu0: its
# bags converted to ROS 2). Bags from `brightvo convert euroc` use the default topics and carry
# /tf_static; here the extrinsics must be set from the sequence's cam0 sensor.yaml (T_BS;
# body = the IMU frame).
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
