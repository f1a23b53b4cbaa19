# KITTI odometry sequences with ground truth (00-10), converted on the fly from the official
# layout. Point root at your copy (the folder holding sequences/ and poses/). KITTI odometry has
# no IMU: only camera-only configurations run here (the KITTI raw OXTS IMU is not converted yet).
# The stereo pair (image_0 / image_1) gives the classical front end metric scale.
#   brightvo evaluate-suite suites/kitti.yaml --out runs/suite_kitti
name: kitti
config: ../config/kitti.yaml
sequences:
  - {name: '00', condition: day, kitti: {root: /data/kitti/dataset, sequence: '00'}}
  - {name: '05', condition: day, kitti: {root: /data/kitti/dataset, sequence: '05'}}
  - {name: '06', condition: day, kitti: {root: /data/kitti/dataset, sequence: '06'}}
  - {name: '07', condition: day, kitti: {root: /data/kitti/dataset, sequence: '07'}}
  - {name: '09', condition: day, kitti: {root: /data/kitti/dataset, sequence: '09'}}
  - {name: '10', condition: day, kitti: {root: /data/kitti/dataset, sequence: '10'}}
configurations:
  - {name: geometric, frontend: geometric, imu: false}
  - {name: brightvo, frontend: brightvo, imu: false, checkpoint: /data/checkpoints/kitti.safetensors}
quoted:
  # ORB-SLAM2 (stereo) on sequence 00 as published (Mur-Artal & Tardos 2017, Table II); our
  # evaluator reproduces it from ORB-SLAM2's own trajectory (test/core/evaluation)
  - {system: ORB-SLAM2 stereo, source: 'Mur-Artal & Tardos 2017, Table II', sequence: '00',
     t_rel_pct: 0.70, r_rel_deg_per_100m: 0.25}
