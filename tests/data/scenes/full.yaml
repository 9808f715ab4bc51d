# Every field given, mostly with non-default values (tests/scene/test_scene_io.cpp checks them).
format: 1
time_step: 0.005
gravity: [0, 0, -9.8]
robot:
  urdf: ../../../data/robots/arm5.urdf
  base_link: base_link
  tip_link: tool0
  base_pose: {position: [-0.9492, 0.01, -0.514159], rpy: [0, 0, 0.1]}
  initial_joints: [0.1, -0.2, 0.3, -0.1, 0.05]
  joint_lower: [.nan, -2.0, .nan, .nan, -1.0]
  joint_upper: [.nan, 2.0, .nan, .nan, 1.0]
  max_joint_step: 0.02
  cylinder_pose: {position: [0, 0, 0.01], quaternion: [1, 0, 0, 0]}
soft_part:
  cylinder: {radius: 0.025, length: 0.05, layers: 6, nodes_per_layer: 9}
  material: {young_modulus: 18e6, poisson_ratio: 0.4, density: 1050}
  damping: {mass: 0.2, stiffness: 0.02}
  rotation: large
probe:
  mass: 0.2
  length: 0.18
  radius: 0.011
  mesh: meshes/prostate.stl
  tip: [0, 0, 0.18]
  needle_origin: [0.01, 0, 0.17]
  needle_direction: [0, 0, 2]
  needle_max_depth: 0.07
  collision_samples: 11
  contact_sides: 4
  contact_side_angle: 0.1
patient:
  grid_min: [-0.08, -0.08, -0.06]
  grid_max: [0.12, 0.08, 0.12]
  grid_nodes: [5, 6, 3]
  tissue: {young_modulus: 4e3, poisson_ratio: 0.1, density: 1010}
  damping: {mass: 0.3, stiffness: 0.03}
  fixed_sides: [x_max, y_min, y_max]
  spring_stiffness: 2e5
  bed_height: 0.01
  bed_height_min: -0.04
  bed_height_max: 0.06
  prostate_voxel_size: 0.005
  tangent_refresh_angle: 0.02
  organs:
    - {name: rectum, role: rectum, mesh: meshes/rectum.stl}
    - {name: prostate, role: prostate, mesh: meshes/prostate.stl,
       material: {young_modulus: 2e3}}
    - {name: bladder, role: bladder, mesh: meshes/bladder.stl}
    - {name: pubic_bone, role: bone, mesh: meshes/pubic_bone.stl}
targets:
  - {name: a, center: [0.03, 0, 0.03], radius: 0.004}
  - {name: b, center: [0.02, 0.01, 0.025]}
planning:
  insertion_waypoints:
    - {position: [-0.10, 0, 0]}
    - {position: [-0.06, 0, 0], axis: [1, 0, 0], roll: 0.1}
    - {position: [0.0, 0, 0.005], rpy: [0, 1.5707963267948966, 0]}
  waypoint_step: 0.003
  waypoint_step_angle: 0.02
  insertion_tolerance: 0.002
  insertion_tolerance_angle: 0.03
  alignment_tolerance: 2e-4
  insertion_frame_cap: 300
  alignment_frame_cap: 200
  epsilon: 1e-2
  w_rot: 0.1
  force_max: 4.0
  force_min: 0.5
  bed_search: false
  bed_search_evaluations: 8
  rest_velocity_tol: 2e-3
  rest_tip_step: 2e-5
  rest_target_step: 3e-5
  rest_frames: 8
  stall_frames: 40
  force_weight: 2e-4
  motion_weight: 5e-4
  depth_range: [0.015, 0.07]
  max_penetration: 2e-4
  bed_step: 0.005
  bed_tolerance: 0.002
  min_force_margin: 0.5
  min_lesion_margin: 0.001
  robustness:
    enabled: false
    tissue_modulus_scales: [0.7, 1.5]
    prostate_modulus_scales: [0.5]
    cylinder_modulus_scales: [0.8, 1.2]
    registration_offset: 0.003
    settle_frame_cap: 50
