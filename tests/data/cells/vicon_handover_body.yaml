# A UR5 with whole-body protection (control_points: auto) beside the recorded handover take
# (HumanRobotHandover, MIT licence, (c) 2023 Jakob Thumm; see
# ../../../../shared/data/human_motion/README.md), the whole upper body as regions
# (`body: upper_body`: hands, lower and upper arms as chains of spheres, chest, head), and
# the take placed by `isocert place CELL --segment right_hand` so that the right hand meets
# the task point at 0.94 s. The take is read from ../shared.
schema_version: 1
name: ur5-vicon-handover-body
description: UR5 (auto spheres) and the whole upper body of a recorded handover, placed across the path.
robot:
  urdf: ../../../cells/robots/ur5.urdf
  initial_q: [0, -1.57, 1.57, -1.57, -1.57, 0]
  joint_velocity_limit: 1.8
  joint_acceleration_limit: 40
  effective_mass: 10
  control_points:
    - {frame: tool0, radius: 0.05}
    - auto
human:
  body: upper_body
  motion:
    type: vicon_csv
    file: ../../../../shared/data/human_motion/vicon/HumanRobotHandover/0.csv
    placement:                       # isocert place ... --segment right_hand
      delay: 0.0
      offset: [-0.1114, -0.5181, 0.1816]
      rotation_rpy_deg: [0.0, 0.0, 120.0]
      scale: 1.0
      start_at: 1.5
      time_scale: 1.0
    max_gap: 0.1
  sensing: {rate_hz: 60, noise_std: 0.002, margin: 0.01}
task:
  waypoints: [[0.49, 0.11, 0.43], [0.49, -0.35, 0.43]]
  speed: 0.8
  acceleration: 4.0
  cycles: 1
sim:
  methods: [nominal, zcbf]
