# Defaults for bags made by `brightvo simulate` (and the sample bags in bags/).
# The extrinsics are read from the bag's /tf_static; the values here are the fallback.
vo_node:
  ros__parameters:
    image_transport: compressed  # the sample bags carry PNG CompressedImage
    topics:
      image: /camera/image_raw
      camera_info: /camera/camera_info
      right_image: /camera/right/image_raw
      right_camera_info: /camera/right/camera_info
      imu: /imu/data
      ground_truth: /ground_truth/odom
    extrinsics:
      body_cam_xyz_m: [1.0, 0.0, 1.65]
      body_cam_quat_xyzw: [-0.5, 0.5, -0.5, 0.5]
      body_imu_xyz_m: [0.0, 0.0, 0.0]
      body_imu_quat_xyzw: [0.0, 0.0, 0.0, 1.0]
    imu:
      # the simulator's automotive MEMS IMU
      gyro_noise_rad_s_sqrthz: 2.4e-4
      accel_noise_m_s2_sqrthz: 1.7e-3
      gyro_bias_walk_rad_s2_sqrthz: 2.0e-5
      accel_bias_walk_m_s3_sqrthz: 3.0e-4
