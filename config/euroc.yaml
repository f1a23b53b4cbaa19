# EuRoC MAV under the dataset's own topic names (/cam0/image_raw, /cam1/image_raw, /imu0), as
# its ROS bags and `brightvo convert euroc` have them. The converted bag carries both cameras'
# CameraInfos (raw K and D, the pair's rectification in R and P) and /tf_static (base_link =
# the IMU frame -> cam0, cam1, imu0 from the sensor.yaml T_BS): stereo + IMU by default,
# `brightvo run --mono` for one camera + IMU. A bag without /tf_static needs the extrinsics
# below set from cam0's T_BS.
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
