# The paper's setup (Table I) with whole-body protection: besides the tool sphere, spheres that
# contain every moving link's collision geometry (`auto`, at most 2 cm radial overshoot) get
# ZCBF rows, so the filter protects every part of the arm that can touch the person.
# Units are SI: m, s, kg, N, N/m, rad. `isocert schema` prints the full JSON Schema.
schema_version: 1
name: ur5-paper-whole-body
description: UR5 with the paper's Table I limits, every link protected; a human lower arm near the tool path.
robot:
  urdf: robots/ur5.urdf              # relative to this file
  base_position: [0, 0, 0]           # m
  joints: null                       # every movable joint of the URDF, in URDF order
  initial_q: [0, -1.57, 1.57, -1.57, -1.57, 0]   # rad
  joint_velocity_limit: 1.8          # rad/s (paper Table I)
  joint_acceleration_limit: 40       # rad/s^2 (paper Table I)
  payload: 0.0                       # kg
  effective_mass: 10                 # m_r, kg (paper Table I; M/2 + m_l would give 8.5 kg)
  control_points:
    - {frame: tool0, radius: 0.05}   # the tool (the task frame)
    - auto                           # spheres named <link>.s<k> around every moving link
  sphere_overshoot: 0.02             # m
human:
  regions:
    - id: arm
      region: lower_arms_and_wrist_joints
      limits: {force: 60, stiffness: 40000, mass: 2}   # paper Table I: N, N/m, kg
      contact: transient
      radius: 0.05
  # The paper's deterministic obstacle: an arm moving back and forth across the tool path.
  motion:
    type: periodic
    center: [0.49, -0.12, 0.39]      # m: halfway along the tool path, 4 cm below it (spheres overlap)
    amplitude: [0.25, 0.0, 0.0]      # m: across the path (x), peak speed 2 pi A / T = 0.4 m/s
    period: 3.9                      # s
    phase: 0.0                       # rad
  # Ideal tracking, as the paper's simulation (a deterministic obstacle known exactly).
  # A 60 Hz camera with noise: {rate_hz: 60, noise_std: 0.002, margin: 0.01}.
  sensing: {rate_hz: 500, noise_std: 0.0, latency: 0.0}   # Hz, m, s
task:
  frame: tool0
  waypoints: [[0.49, 0.11, 0.43], [0.49, -0.35, 0.43]]     # m; the cycle closes back to the first
  speed: 0.8                         # m/s
  acceleration: 4.0                  # m/s^2
  profile: minimum_jerk
  cycles: 2
controller: {dt: 0.002, kp: 60, kd: 20}
safety:
  gamma: [1, 15]
  braking: paper
  v_star: 0.0
  set: paper
  ellipses: 100
sim:
  mode: kinematic
  seed: 0
  # The arm is always within reach of some link: at gamma 1 the filter holds the robot back
  # so often (about 11 % of steps braking after infeasible QPs) that its cycle takes about
  # 19 s; the default horizon (2 x the slowest planned reference + 2 s, 10.6 s) would end the
  # run before it is done (INCOMPLETE). The same horizon for every method.
  duration: 24.0                     # s
