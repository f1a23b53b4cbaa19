# The simulator's five lighting conditions, 60 s each, generated on the fly (same route: seed 1)
# at half KITTI size, each run with the classical front end and the network, with and without
# the IMU. Seeds 1 are not among the demo checkpoint's training, validation or calibration drives
# (seeds 1000-1199, 200-204, 300-304).
#   brightvo evaluate-suite suites/sim_conditions.yaml --out runs/suite_sim   (~30 min, 2 cores)
name: sim_conditions
config: ../config/sim.yaml
sequences:
  - {name: day, condition: day, simulate: {duration: 60, seed: 1, scale: 0.5}}
  - {name: dusk, condition: dusk, simulate: {duration: 60, seed: 1, scale: 0.5}}
  - {name: night, condition: night, simulate: {duration: 60, seed: 1, scale: 0.5}}
  - {name: midnight, condition: midnight, simulate: {duration: 60, seed: 1, scale: 0.5}}
  - {name: rain, condition: rain, simulate: {duration: 60, seed: 1, scale: 0.5}}
configurations:
  - {name: geometric+imu, frontend: geometric}
  - {name: tracks+imu, frontend: tracks}
  - {name: hybrid+imu, frontend: hybrid}
  - {name: geometric, frontend: geometric, imu: false}
  - {name: imu, frontend: none}
  - {name: brightvo+imu, frontend: brightvo}
  - {name: brightvo, frontend: brightvo, imu: false}
