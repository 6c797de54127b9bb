# Malformed cell files, one per class of input error (issue "Foundation", item 8).
#
# Each case is the bundled cell cells/ur5_paper.yaml (robot.urdf made absolute) with
# `set` (key path -> new value) and `delete` (key paths) applied, or a raw `text` file, or
# `missing: true` (no file at all). The *.urdf files of this folder are copied next to the
# written cell, so `robot.urdf: not_xml.urdf` names one of them. `stage` is where the case
# must be refused:
#   yaml   - isocert.model.cell.read_yaml (syntax, duplicate keys, unreadable file)
#   schema - isocert.model.cell.parse_cell (not a mapping, unknown keys, types, signs, versions)
#   load   - isocert.model.build.load_cell only (needs the URDF: files, frames, joints, lengths,
#            body regions); parse_cell must accept these.
# `key_path` is the CellError.key_path expected exactly; every `expected` fragment must appear
# (case-insensitive) in CellError.expected and on stderr of `isocert validate`.
cases:
  - id: yaml_syntax_error
    stage: yaml
    text: "schema_version: 1\nname: [ur5\nrobot: {}\n"
    key_path: ""
    expected: ["invalid YAML", "line 3"]
  - id: yaml_bad_indentation
    stage: yaml
    text: "schema_version: 1\nname: x\n  robot: 1\n"
    key_path: ""
    expected: ["invalid YAML", "line 3"]
  - id: duplicate_key
    stage: yaml
    text: "schema_version: 1\nname: a\nname: b\n"
    key_path: ""
    expected: ["duplicate key 'name'", "line 3"]
  - id: duplicate_nested_key
    stage: yaml
    text: "schema_version: 1\nrobot:\n  payload: 1\n  urdf: a.urdf\n  payload: 2\n"
    key_path: ""
    expected: ["duplicate key 'payload'", "line 5"]
  - id: not_utf8
    stage: yaml
    text: !!binary /v8AbmFtZQ==
    key_path: ""
    expected: ["UTF-8"]
  - id: missing_file
    stage: yaml
    missing: true
    key_path: ""
    expected: ["file not found"]
  - id: empty_file
    stage: schema
    text: ""
    key_path: ""
    expected: ["mapping", "NoneType"]
  - id: comments_only
    stage: schema
    text: "# nothing here\n"
    key_path: ""
    expected: ["mapping"]
  - id: top_level_list
    stage: schema
    text: "- schema_version: 1\n- name: x\n"
    key_path: ""
    expected: ["mapping", "list"]
  - id: top_level_scalar
    stage: schema
    text: "ur5\n"
    key_path: ""
    expected: ["mapping", "str"]
  - id: schema_version_2
    stage: schema
    set: {schema_version: 2}
    key_path: schema_version
    expected: ["schema_version 1"]
  - id: schema_version_missing
    stage: schema
    delete: [schema_version]
    key_path: schema_version
    expected: ["required key is missing"]
  - id: human_missing
    stage: schema
    delete: [human]
    key_path: human
    expected: ["required key is missing"]
  - id: urdf_missing_key
    stage: schema
    delete: [robot.urdf]
    key_path: robot.urdf
    expected: ["required key is missing"]
  - id: unknown_top_level_key
    stage: schema
    set: {descripton: typo of description}
    key_path: descripton
    expected: ["unknown key", "isocert schema"]
  - id: unknown_robot_key
    stage: schema
    set: {robot.paylod: 1.0}
    key_path: robot.paylod
    expected: ["unknown key"]
  - id: unknown_control_point_key
    stage: schema
    set: {"robot.control_points[0].frmae": tool0}
    key_path: "robot.control_points[0].frmae"
    expected: ["unknown key"]
  - id: unknown_limits_key
    stage: schema
    set: {"human.regions[0].limits.stifness": 40000}
    key_path: "human.regions[0].limits.stifness"
    expected: ["unknown key"]
  - id: unknown_section_key
    stage: schema
    set: {safety.ssm.v_hh: 1.6}
    key_path: safety.ssm.v_hh
    expected: ["unknown key"]
  - id: payload_not_a_number
    stage: schema
    set: {robot.payload: heavy}
    key_path: robot.payload
    expected: ["valid number", "'heavy'"]
  - id: control_points_not_a_list
    stage: schema
    set: {robot.control_points: tool0}
    key_path: robot.control_points
    expected: ["valid list", "'tool0'"]
  - id: region_radius_is_a_list
    stage: schema
    set: {"human.regions[0].radius": [0.05]}
    key_path: "human.regions[0].radius"
    expected: ["valid number"]
  - id: name_is_a_mapping
    stage: schema
    set: {name: {a: 1}}
    key_path: name
    expected: ["valid string"]
  - id: base_position_two_values
    stage: schema
    set: {robot.base_position: [0, 0]}
    key_path: robot.base_position
    expected: ["at least 3"]
  - id: contact_unknown
    stage: schema
    set: {"human.regions[0].contact": slow}
    key_path: "human.regions[0].contact"
    expected: ["'transient' or 'quasi_static'", "'slow'"]
  - id: payload_negative
    stage: schema
    set: {robot.payload: -1}
    key_path: robot.payload
    expected: ["greater than or equal to 0", "-1"]
  - id: effective_mass_zero
    stage: schema
    set: {robot.effective_mass: 0}
    key_path: robot.effective_mass
    expected: ["greater than or equal to 0.01 kg", "got 0"]
  - id: moving_mass_negative
    stage: schema
    set: {robot.moving_mass: -17.0}
    key_path: robot.moving_mass
    expected: ["greater than or equal to 0.01 kg", "-17"]
  - id: stiffness_zero
    stage: schema
    set: {"human.regions[0].limits.stiffness": 0}
    key_path: "human.regions[0].limits.stiffness"
    expected: ["greater than 0", "got 0"]
  - id: human_mass_negative
    stage: schema
    set: {"human.regions[0].limits.mass": -2}
    key_path: "human.regions[0].limits.mass"
    expected: ["greater than 0", "-2"]
  - id: force_zero
    stage: schema
    set: {"human.regions[0].limits.force": 0}
    key_path: "human.regions[0].limits.force"
    expected: ["greater than 0"]
  - id: control_point_radius_negative
    stage: schema
    set: {"robot.control_points[0].radius": -0.05}
    key_path: "robot.control_points[0].radius"
    expected: ["greater than or equal to 0"]
  - id: no_control_points
    stage: schema
    set: {robot.control_points: []}
    key_path: robot.control_points
    expected: ["at least 1"]
  - id: duplicate_region_ids
    stage: schema
    set: {"human.regions[1]": {id: arm, region: hands_and_fingers}}
    key_path: human.regions
    expected: ["unique", "arm"]
  - id: urdf_file_missing
    stage: load
    set: {robot.urdf: missing.urdf}
    key_path: robot.urdf
    expected: ["not found", "missing.urdf"]
  - id: urdf_not_in_pybullet_data
    stage: load
    set: {robot.urdf: "pybullet_data://no_such_robot/robot.urdf"}
    key_path: robot.urdf
    expected: ["not found", "pybullet_data"]
  - id: urdf_not_xml
    stage: load
    set: {robot.urdf: not_xml.urdf}
    key_path: robot.urdf
    expected: ["cannot read URDF", "not_xml.urdf"]
  - id: urdf_not_a_robot
    stage: load
    set: {robot.urdf: not_a_robot.urdf}
    key_path: robot.urdf
    expected: ["not a URDF", "<sdf>"]
  - id: urdf_without_velocity_limits
    stage: load
    set:
      robot.urdf: no_velocity_limit.urdf
      robot.initial_q: null
      robot.joint_velocity_limit: null
      robot.control_points: [{frame: tip}]
    key_path: robot.joint_velocity_limit
    expected: ["rad/s", "no positive velocity limit"]
  - id: unknown_frame
    stage: load
    set: {"robot.control_points[0].frame": tool9}
    key_path: "robot.control_points[0].frame"
    expected: ["no frame named 'tool9'", "tool0"]
  - id: unknown_second_frame
    stage: load
    set: {"robot.control_points[1]": {frame: elbow}}
    key_path: "robot.control_points[1].frame"
    expected: ["no frame named 'elbow'"]
  - id: unknown_joint
    stage: load
    set:
      robot.joints: [shoulder_pan_joint, shoulder_lift_joint, elbow, wrist_1_joint,
                     wrist_2_joint, wrist_3_joint]
    key_path: robot.joints
    expected: ["'elbow'", "elbow_joint"]
  - id: unknown_locked_joint
    stage: load
    set:
      robot.joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint,
                     wrist_2_joint]
      robot.locked: {wrist3_joint: 0.0}
    key_path: robot.locked
    expected: ["'wrist3_joint'", "wrist_3_joint"]
  - id: unknown_region_key
    stage: load
    set: {"human.regions[0].region": lower_armz}
    key_path: "human.regions[0].region"
    expected: ["unknown body region 'lower_armz'"]
  - id: inline_region_incomplete
    stage: load
    set: {"human.regions[0].region": null, "human.regions[0].limits": {force: 60}}
    key_path: "human.regions[0].limits"
    expected: ["stiffness_N_per_m", "human_mass_kg"]
  - id: initial_q_five_values
    stage: load
    set: {robot.initial_q: [0, -1.57, 1.57, -1.57, -1.57]}
    key_path: robot.initial_q
    expected: ["6 values", "got 5"]
  - id: initial_q_outside_limits
    stage: load
    set: {robot.initial_q: [0, -1.57, 1.57, -1.57, -1.57, 7.0]}
    key_path: "robot.initial_q[5]"
    expected: ["wrist_3_joint", "got 7"]
  - id: joint_velocity_limit_five_values
    stage: load
    set: {robot.joint_velocity_limit: [1.8, 1.8, 1.8, 1.8, 1.8]}
    key_path: robot.joint_velocity_limit
    expected: ["6 values", "got 5"]
  - id: joint_acceleration_limit_seven_values
    stage: load
    set: {robot.joint_acceleration_limit: [40, 40, 40, 40, 40, 40, 40]}
    key_path: robot.joint_acceleration_limit
    expected: ["6 values", "got 7"]
