# The human + exoskeleton plant. Every number's source is in sts_repro/model/README.md.
defaults:
  - /schema/plant@_here_   # the keys and their types: sts_repro/config/plant.py
  - _self_

subject:
  # Human plus exoskeleton, as the paper's "total mass of approximately 75 kg". The human's
  # segment masses are (mass_kg - exoskeleton mass) x Winter's fractions.
  mass_kg: 75.0
  height_m: 1.75

# Winter, Biomechanics and Motor Control of Human Movement (4th ed., 2009), Table 4.1:
# segment mass / body mass, length / height, COM from the proximal joint / length,
# radius of gyration about the COM / length.
segments:
  hat: {mass_fraction: 0.678, length_fraction: 0.288, com_fraction: 0.626, gyration_fraction: 0.496}
  # The HAT's part below the lumbar joint (the rest of the HAT is the upper body, so that
  # the two are the HAT exactly). Winter's pelvis (L4-L5 to greater trochanter): mass
  # 0.142, COM 0.105 of its length below L4-L5 (0.895 above the hip). Lumbar joint 0.09 H
  # above the hips (de Leva 1996 omphalion-mid-hip 0.0837 H; ANSUR II iliocristale-
  # trochanterion 0.092 H); radius of gyration de Leva's lower trunk, 0.551 x 0.0837 H.
  pelvis: {mass_fraction: 0.142, length_fraction: 0.09, com_fraction: 0.895, gyration_fraction: 0.512}
  thigh: {mass_fraction: 0.100, length_fraction: 0.245, com_fraction: 0.433, gyration_fraction: 0.323}
  shank: {mass_fraction: 0.0465, length_fraction: 0.246, com_fraction: 0.433, gyration_fraction: 0.302}
  foot: {mass_fraction: 0.0145, length_fraction: 0.152, com_fraction: 0.50, gyration_fraction: 0.475}
  # The arm (parts of the HAT: the upper body is the HAT less the pelvis and the arms
  # hanging along the torso). Winter's upper arm (glenohumeral to elbow), forearm (elbow
  # to wrist), hand (wrist to the second finger's knuckle); the hand rides on the forearm.
  upper_arm: {mass_fraction: 0.028, length_fraction: 0.186, com_fraction: 0.436, gyration_fraction: 0.322}
  forearm: {mass_fraction: 0.016, length_fraction: 0.146, com_fraction: 0.430, gyration_fraction: 0.303}
  hand: {mass_fraction: 0.006, length_fraction: 0.108, com_fraction: 0.506, gyration_fraction: 0.297}

geometry:
  hip_separation_fraction: 0.10   # distance between hip joint centres / height
  ankle_height_fraction: 0.039    # Winter's ankle height / height
  heel_fraction: 0.20             # part of the foot length behind the ankle
  thigh_radius_m: 0.07
  shank_radius_m: 0.05
  trunk_radius_m: 0.14
  shoulder_separation_fraction: 0.259  # Winter's Fig. 4.1 shoulder width / height
  arm_radius_m: 0.04
  seat_contact_radius_m: 0.07     # buttock/thigh contact sphere under each hip
  seat_contact_offset_m: 0.0      # its centre, from the hip along the thigh: under the hip, where the ischial tuberosities bear
  exo_lateral_offset_m: 0.07      # exoskeleton links ride on the outside of each segment

# The paper's Table 1 (mass kg, COM m in the link's CAD frame, principal moments g m^2).
# "segment" is the body the link rides; "origin" its CAD origin on that body; the CAD y
# axis is taken along the segment away from that joint (the paper gives no frames).
exoskeleton:
  backboard: {link: L1, segment: pelvis, origin: pelvis, bilateral: false, mass_kg: 0.3575, com_m: [0, 0.010, 0.086], inertia_gm2: [1.655, 10.700, 9.067]}
  hip_rotation_bracket: {link: L2, segment: pelvis, origin: hip, bilateral: true, mass_kg: 0.1823, com_m: [0, 0.059, 0], inertia_gm2: [0.1245, 0.0964, 0.1257]}
  hip_flex_connector: {link: L3, segment: hip_yoke, origin: hip, bilateral: true, mass_kg: 0.0537, com_m: [0.003, 0.011, 0.003], inertia_gm2: [0.0801, 0.0289, 0.0517]}
  hip_joint_connector: {link: L4, segment: thigh, origin: hip, bilateral: true, mass_kg: 0.0682, com_m: [0.003, 0.030, 0.007], inertia_gm2: [0.1851, 0.034, 0.1517]}
  thigh_link: {link: L5, segment: thigh, origin: hip, bilateral: true, mass_kg: 0.4594, com_m: [0, 0.1475, 0], inertia_gm2: [3.358, 0.1241, 3.357]}
  knee_joint_connector: {link: L6, segment: shank, origin: knee, bilateral: true, mass_kg: 0.0682, com_m: [0.003, 0.030, 0.0067], inertia_gm2: [0.1851, 0.0340, 0.1517]}
  shank_link: {link: L7, segment: shank, origin: knee, bilateral: true, mass_kg: 0.3474, com_m: [0, 0.1125, 0], inertia_gm2: [1.510, 0.0942, 1.508]}
  ankle_joint_connector: {link: L8, segment: shank, origin: ankle, bilateral: true, mass_kg: 0.0682, com_m: [0.003, 0.031, 0.0068], inertia_gm2: [0.1851, 0.034, 0.1517]}
  foot: {link: L9, segment: foot, origin: ankle, bilateral: true, mass_kg: 0.3656, com_m: [0.046, 0.064, -0.05], inertia_gm2: [1.455, 1.624, 0.6283]}

joints:
  damping_nms_per_rad: 0.5        # all hinges: numerical/tissue damping
  armature_kgm2: 0.01              # passive hip rotation hinges
  # Reflected rotor inertia of each actuated joint (rotor ~1e-4 kg m^2 through a ~170:1
  # drive; identified exoskeleton and humanoid joints: 1.4-9 kg m^2). It also sets the
  # smallest inertia the discrete 1 kHz loop sees: with 2.0 or less the paper's
  # derivative gains (in degrees) chatter between the torque limits on the closed chain,
  # whose hip no longer carries the trunk rigidly (docs/reproduction-notes.md).
  actuator_armature_kgm2: 3.0
  hip_rotation_stiffness_nm_per_rad: 50.0   # passive, not actuated (paper Sec. 2.1)
  hip_rotation_damping_nms_per_rad: 5.0
  range_deg:
    hip: [-30, 130]
    knee: [-5, 140]
    ankle: [-40, 40]
    hip_rotation: [-30, 30]
    trunk: [-30, 60]               # lumbar flexion (trunk on pelvis)
    shoulder: [-60, 180]           # shoulder flexion (arm forward of the torso)
    elbow: [0, 150]                # elbow flexion

# The human's own lumbar control (docs/reproduction-notes.md: the trunk): a PD on the
# lumbar joint towards the reference's trunk angle plus the trunk's bias torque at the
# joint (gravity support). Effective trunk stiffness and damping of Moorhouse & Granata
# (2005), 2.78 N/mm and 314 N s/m at T10, times r^2 with r = 0.336 m from their
# effective mass (37 kg) and the upper body's inertia about the lumbar joint.
trunk_servo:
  stiffness_nm_per_rad: 300.0
  damping_nms_per_rad: 35.0

# The human's shoulder and elbow (docs/reproduction-notes.md: the arms): the same servo
# towards the reference's arm angles. The diagonal of the human arm's joint stiffness
# and viscosity of Shadmehr & Mussa-Ivaldi (1994, J Neurosci 14:3208; K = [15 6; 6 16]
# N m/rad, B = [2.3 0.9; 0.9 2.4] N m s/rad, shoulder and elbow).
arm_servo:
  shoulder: {stiffness_nm_per_rad: 15.0, damping_nms_per_rad: 2.3}
  elbow: {stiffness_nm_per_rad: 16.0, damping_nms_per_rad: 2.4}

# Symmetric actuator limits per joint type (tau_min = -tau_max). The paper gives none.
torque_limit_nm: {hip: 200.0, knee: 200.0, ankle: 120.0}

postures_deg:
  # The synthetic generator's seated start (reference.synthetic.seated_deg); the plant
  # starts at the reference's first sample, whatever its source. Knee 90, shank 15 deg
  # forward: with the arms swung forward to the recording's seat-off angles the hip
  # reaches the COM 2 cm inside the heel at 102 deg (with ankle 12 it would need 115,
  # docs/reproduction-notes.md). Pelvis 7.8 deg posterior and trunk 16.6 deg forward of vertical as the
  # shared recording seated (hip = knee - ankle - 7.8, trunk = 16.6 + 7.8); the arms
  # hanging at the sides (where they are seated does not move the COM at seat-off).
  seated: {hip: 67.2, knee: 90.0, ankle: 15.0, trunk: 24.4, shoulder: 0.0, elbow: 0.0}
  standing: {hip: 0.0, knee: 0.0, ankle: 0.0, trunk: 0.0, shoulder: 0.0, elbow: 0.0}

physics:
  timestep_s: 0.001
  # With MuJoCo's default weld solref (0.02 1) the welded foot slips up to 4 mm under
  # load; 0.004 1 keeps it under 0.2 mm (measured in sts_repro/model/README.md).
  weld_solref: [0.004, 1.0]
