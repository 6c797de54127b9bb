# A UR5 beside a person recorded with Vicon (CollaborativeHammering, MIT licence, (c) 2023 Jakob Thumm;
# see ../../../../shared/data/human_motion/README.md). The take is read from ../shared.
schema_version: 1
name: ur5-vicon-hammering
description: UR5 pick-and-place beside a recorded person (CollaborativeHammering), hand, forearm and head.
robot:
  urdf: ../../../cells/robots/ur5.urdf
  initial_q: [0, -1.57, 1.57, -1.57, -1.57, 0]
  joint_velocity_limit: 1.8
  joint_acceleration_limit: 40
  effective_mass: 10
  control_points:
    - {frame: tool0, radius: 0.05}
    - {frame: wrist_2_link, radius: 0.07}
human:
  regions:
    - {id: hand, region: hands_and_fingers, contact: transient, radius: 0.05}
    - {id: forearm, region: lower_arms_and_wrist_joints, contact: transient, radius: 0.05}
    - {id: head, region: skull_and_forehead, contact: transient, radius: 0.12}
  motion:
    type: vicon_csv
    file: ../../../../shared/data/human_motion/vicon/CollaborativeHammering/0.csv
    segments: {hand: right_hand, forearm: right_elbow, head: head}
    placement: {offset: [0.11, 0.881, 0.074], rotation_rpy_deg: [0, 0, 0]}   # m: right hand about 0.26 m beside the tool path
    max_gap: 0.1
  sensing: {rate_hz: 60, noise_std: 0.002, margin: 0.01}
task:
  waypoints: [[0.49, 0.11, 0.43], [0.49, -0.35, 0.43]]
  speed: 0.8
  acceleration: 4.0
  cycles: 1
sim:
  methods: [nominal, ssm, zcbf]
