# Defaults for KiC4R bags made by `brightvo convert kic4r` (KITTI layout + imu.txt).
# Extrinsics come from the bag's /tf_static (calib.txt's T_cam_imu); these are the fallback.
vo_node:
  ros__parameters:
    topics:
      image: /camera/image_raw
      camera_info: /camera/camera_info
      right_image: /camera/right/image_raw
      right_camera_info: /camera/right/camera_info
      imu: /imu/data
      ground_truth: /ground_truth/odom
    extrinsics:
      # KiC4R puts base_link at the left camera with REP-103 axes
      body_cam_xyz_m: [0.0, 0.0, 0.0]
      body_cam_quat_xyzw: [-0.5, 0.5, -0.5, 0.5]
