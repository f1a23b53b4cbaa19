# KiC4R (the paper's low-light CARLA set: KITTI layout + imu.txt, see docs/datasets.md).
# Point root at your copy; name each sequence's lighting condition.
#   brightvo evaluate-suite suites/kic4r.yaml --out runs/suite_kic4r
name: kic4r
config: ../config/kic4r.yaml
sequences:
  - {name: '00', condition: day, kic4r: {root: /data/kic4r, sequence: '00'}}
  - {name: '01', condition: dusk, kic4r: {root: /data/kic4r, sequence: '01'}}
  - {name: '02', condition: night, kic4r: {root: /data/kic4r, sequence: '02'}}
  - {name: '03', condition: rain, kic4r: {root: /data/kic4r, sequence: '03'}}
configurations:
  - {name: geometric+imu, frontend: geometric}
  - {name: geometric, frontend: geometric, imu: false}
  - {name: imu, frontend: none}
  - {name: brightvo+imu, frontend: brightvo, checkpoint: /data/checkpoints/kic4r.safetensors}
  - {name: brightvo, frontend: brightvo, imu: false, checkpoint: /data/checkpoints/kic4r.safetensors}
