# ISO/TS 15066:2016 Annex A: biomechanical limits for power and force limiting (PFL).
#
# Transcribed from /work/shared/reference/iso_ts_15066_annex_a.md, a reconstruction from public
# sources that quote the standard (the standard itself is not reproduced). isocert reads this file
# with isocert.regions.load_body_regions(), which converts every value to SI once, at load time.
#
# Format. Every number is one flow mapping, with the value exactly as published:
#   {value: <number>, unit: <published unit>, sources: "2+" | "1", table: A.2 | A.3 | A.4,
#    edition: "ISO/TS 15066:2016"}
# sources: "2+" = seen in two or more independent public sources, "1" = one source only.
# Units used here, and the SI unit the loader converts them to:
#   effective_mass      kg      -> kg
#   spring_constant     N/mm    -> N/m  (x 1000)
#   force_quasi_static  N       -> N
#   pressure_*          N/cm^2  -> Pa   (x 10 000)
#   published_energy    J       -> J
#
# Tables. Effective mass m_h and spring constant k: Table A.3 (body model). Quasi-static force
# (per region) and quasi-static pressure (per specific area): Table A.2 (biomechanical limits);
# the reference note lists the forces beside the body model, the standard's table of limits is
# A.2. Published energies: Table A.4, transient contact; null where no public source was found.
#
# Transient contact (clause A.3.2). Permissible force and pressure are transient_factor (2) times
# the quasi-static values, EXCEPT skull and forehead and face, where transient contact is NOT
# permissible: transient_permissible: false, so isocert uses F_max = 0, v_PFL = 0, E_max = 0.
# Implementations disagree here (some apply the factor 2 to the head too, and the face's Table
# A.4 energy of 0.11 J equals (2 x 65 N)^2 / (2 x 75 N/mm)); "not permissible" is the default.
# A cell file may override any value of a region (force, stiffness, mass) for its own use.
#
# Table A.4 energies are kept for display beside E_max = F^2 / (2 k) computed from Table A.2/A.3.
# Recomputed with transient F they agree to the published two significant figures, except hands
# and fingers: (2 x 140 N)^2 / (2 x 75 N/mm) = 0.5227 J against 0.49 J published.
#
# Specific areas 19 and 20 (forefinger end joint, dominant / non-dominant) appear in the opposite
# order in some sources; the order and values below follow the reference note.

format_version: 1
edition: "ISO/TS 15066:2016"
transient_factor: 2

regions:
  skull_and_forehead:
    name: skull and forehead
    effective_mass: {value: 4.4, unit: kg, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    spring_constant: {value: 150, unit: N/mm, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    force_quasi_static: {value: 130, unit: N, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
    transient_permissible: false  # clause A.3.2; see the header
    published_energy: null  # no Table A.4 value seen in public sources
    areas:
      - number: 1
        key: middle_of_forehead
        name: middle of forehead
        pressure_quasi_static: {value: 130, unit: N/cm^2, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
      - number: 2
        key: temple
        name: temple
        pressure_quasi_static: {value: 110, unit: N/cm^2, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
  face:
    name: face
    effective_mass: {value: 4.4, unit: kg, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    spring_constant: {value: 75, unit: N/mm, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    force_quasi_static: {value: 65, unit: N, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
    transient_permissible: false  # clause A.3.2; see the header
    published_energy: {value: 0.11, unit: J, sources: "2+", table: A.4, edition: "ISO/TS 15066:2016"}
    areas:
      - number: 3
        key: masticatory_muscle
        name: masticatory muscle
        pressure_quasi_static: {value: 110, unit: N/cm^2, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
  neck:
    name: neck
    effective_mass: {value: 1.2, unit: kg, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    spring_constant: {value: 50, unit: N/mm, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    force_quasi_static: {value: 150, unit: N, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
    transient_permissible: true
    published_energy: null  # no Table A.4 value seen in public sources
    areas:
      - number: 4
        key: neck_muscle
        name: neck muscle
        pressure_quasi_static: {value: 140, unit: N/cm^2, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
      - number: 5
        key: seventh_neck_muscle
        name: seventh neck muscle
        pressure_quasi_static: {value: 210, unit: N/cm^2, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
  back_and_shoulders:
    name: back and shoulders
    effective_mass: {value: 40, unit: kg, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    spring_constant: {value: 35, unit: N/mm, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    force_quasi_static: {value: 210, unit: N, sources: "1", table: A.2, edition: "ISO/TS 15066:2016"}
    transient_permissible: true
    published_energy: {value: 2.5, unit: J, sources: "1", table: A.4, edition: "ISO/TS 15066:2016"}
    areas:
      - number: 6
        key: shoulder_joint
        name: shoulder joint
        pressure_quasi_static: {value: 160, unit: N/cm^2, sources: "1", table: A.2, edition: "ISO/TS 15066:2016"}
      - number: 7
        key: fifth_lumbar_vertebra
        name: fifth lumbar vertebra
        pressure_quasi_static: {value: 210, unit: N/cm^2, sources: "1", table: A.2, edition: "ISO/TS 15066:2016"}
  chest:
    name: chest
    effective_mass: {value: 40, unit: kg, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    spring_constant: {value: 25, unit: N/mm, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    force_quasi_static: {value: 140, unit: N, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
    transient_permissible: true
    published_energy: {value: 1.6, unit: J, sources: "2+", table: A.4, edition: "ISO/TS 15066:2016"}
    areas:
      - number: 8
        key: sternum
        name: sternum
        pressure_quasi_static: {value: 120, unit: N/cm^2, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
      - number: 9
        key: pectoral_muscle
        name: pectoral muscle
        pressure_quasi_static: {value: 170, unit: N/cm^2, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
  abdomen:
    name: abdomen
    effective_mass: {value: 40, unit: kg, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    spring_constant: {value: 10, unit: N/mm, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    force_quasi_static: {value: 110, unit: N, sources: "1", table: A.2, edition: "ISO/TS 15066:2016"}
    transient_permissible: true
    published_energy: {value: 2.4, unit: J, sources: "1", table: A.4, edition: "ISO/TS 15066:2016"}
    areas:
      - number: 10
        key: abdominal_muscle
        name: abdominal muscle
        pressure_quasi_static: {value: 140, unit: N/cm^2, sources: "1", table: A.2, edition: "ISO/TS 15066:2016"}
  pelvis:
    name: pelvis
    effective_mass: {value: 40, unit: kg, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    spring_constant: {value: 25, unit: N/mm, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    force_quasi_static: {value: 180, unit: N, sources: "1", table: A.2, edition: "ISO/TS 15066:2016"}
    transient_permissible: true
    published_energy: null  # no Table A.4 value seen in public sources
    areas:
      - number: 11
        key: pelvic_bone
        name: pelvic bone
        pressure_quasi_static: {value: 210, unit: N/cm^2, sources: "1", table: A.2, edition: "ISO/TS 15066:2016"}
  upper_arms_and_elbow_joints:
    name: upper arms and elbow joints
    effective_mass: {value: 3, unit: kg, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    spring_constant: {value: 30, unit: N/mm, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    force_quasi_static: {value: 150, unit: N, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
    transient_permissible: true
    published_energy: {value: 1.5, unit: J, sources: "1", table: A.4, edition: "ISO/TS 15066:2016"}
    areas:
      - number: 12
        key: deltoid_muscle
        name: deltoid muscle
        pressure_quasi_static: {value: 190, unit: N/cm^2, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
      - number: 13
        key: humerus
        name: humerus
        pressure_quasi_static: {value: 220, unit: N/cm^2, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
  lower_arms_and_wrist_joints:
    name: lower arms and wrist joints
    effective_mass: {value: 2, unit: kg, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    spring_constant: {value: 40, unit: N/mm, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    force_quasi_static: {value: 160, unit: N, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
    transient_permissible: true
    published_energy: {value: 1.3, unit: J, sources: "1", table: A.4, edition: "ISO/TS 15066:2016"}
    areas:
      - number: 14
        key: radial_bone
        name: radial bone
        pressure_quasi_static: {value: 190, unit: N/cm^2, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
      - number: 15
        key: forearm_muscle
        name: forearm muscle
        pressure_quasi_static: {value: 180, unit: N/cm^2, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
      - number: 16
        key: arm_nerve
        name: arm nerve
        pressure_quasi_static: {value: 180, unit: N/cm^2, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
  hands_and_fingers:
    name: hands and fingers
    effective_mass: {value: 0.6, unit: kg, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    spring_constant: {value: 75, unit: N/mm, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    force_quasi_static: {value: 140, unit: N, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
    transient_permissible: true
    published_energy: {value: 0.49, unit: J, sources: "2+", table: A.4, edition: "ISO/TS 15066:2016"}
    areas:
      - number: 17
        key: forefinger_pad_dominant
        name: forefinger pad, dominant
        pressure_quasi_static: {value: 300, unit: N/cm^2, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
      - number: 18
        key: forefinger_pad_non_dominant
        name: forefinger pad, non-dominant
        pressure_quasi_static: {value: 270, unit: N/cm^2, sources: "1", table: A.2, edition: "ISO/TS 15066:2016"}
      - number: 19
        key: forefinger_end_joint_dominant
        name: forefinger end joint, dominant
        pressure_quasi_static: {value: 280, unit: N/cm^2, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
      - number: 20
        key: forefinger_end_joint_non_dominant
        name: forefinger end joint, non-dominant
        pressure_quasi_static: {value: 220, unit: N/cm^2, sources: "1", table: A.2, edition: "ISO/TS 15066:2016"}
      - number: 21
        key: thenar_eminence
        name: thenar eminence
        pressure_quasi_static: {value: 200, unit: N/cm^2, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
      - number: 22
        key: palm_dominant
        name: palm, dominant
        pressure_quasi_static: {value: 260, unit: N/cm^2, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
      - number: 23
        key: palm_non_dominant
        name: palm, non-dominant
        pressure_quasi_static: {value: 260, unit: N/cm^2, sources: "1", table: A.2, edition: "ISO/TS 15066:2016"}
      - number: 24
        key: back_of_the_hand_dominant
        name: back of the hand, dominant
        pressure_quasi_static: {value: 200, unit: N/cm^2, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
      - number: 25
        key: back_of_the_hand_non_dominant
        name: back of the hand, non-dominant
        pressure_quasi_static: {value: 190, unit: N/cm^2, sources: "1", table: A.2, edition: "ISO/TS 15066:2016"}
  thighs_and_knees:
    name: thighs and knees
    effective_mass: {value: 75, unit: kg, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    spring_constant: {value: 50, unit: N/mm, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    force_quasi_static: {value: 220, unit: N, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
    transient_permissible: true
    published_energy: null  # no Table A.4 value seen in public sources
    areas:
      - number: 26
        key: thigh_muscle
        name: thigh muscle
        pressure_quasi_static: {value: 250, unit: N/cm^2, sources: "2+", table: A.2, edition: "ISO/TS 15066:2016"}
      - number: 27
        key: kneecap
        name: kneecap
        pressure_quasi_static: {value: 220, unit: N/cm^2, sources: "1", table: A.2, edition: "ISO/TS 15066:2016"}
  lower_legs:
    name: lower legs
    effective_mass: {value: 75, unit: kg, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    spring_constant: {value: 60, unit: N/mm, sources: "2+", table: A.3, edition: "ISO/TS 15066:2016"}
    force_quasi_static: {value: 130, unit: N, sources: "1", table: A.2, edition: "ISO/TS 15066:2016"}
    transient_permissible: true
    published_energy: null  # no Table A.4 value seen in public sources
    areas:
      - number: 28
        key: middle_of_shin
        name: middle of shin
        pressure_quasi_static: {value: 220, unit: N/cm^2, sources: "1", table: A.2, edition: "ISO/TS 15066:2016"}
      - number: 29
        key: calf_muscle
        name: calf muscle
        pressure_quasi_static: {value: 210, unit: N/cm^2, sources: "1", table: A.2, edition: "ISO/TS 15066:2016"}
