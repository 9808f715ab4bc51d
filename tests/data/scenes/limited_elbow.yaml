# Test scene (tests/planning/test_biopsy_plan.cpp, BedSearchFindsTheSmallestMove): the default
# scene (data/scenes/prostate_biopsy.yaml) with one target, T1, and an arm whose elbow may not
# bend past -0.32 rad and whose wrist pitch stays within +-0.01 rad. At the nominal bed height
# these limits stall T1's alignment 0.44 mm from the needle line with the contact force at its
# cap; lowering the bed brings the target within the limited arm's reach.
format: 1
time_step: 0.01                 # h [s]
gravity: [0, 0, -9.81]          # [m/s^2] in W; acts on arm, cylinder and probe, not on the tissue

robot:
  urdf: ../../../data/robots/arm5.urdf     # 5 revolute joints: base yaw, shoulder, elbow, wrist pitch, wrist yaw
  base_link: base_link
  tip_link: tool0
  base_pose: {position: [-0.9492, 0, -0.514159], rpy: [0, 0, 0]}
  initial_joints: [0, 0, 0, 0, 0]   # [rad]; the "L" pose, well away from the wrist singularity
  joint_lower: [.nan, .nan, -0.32, -0.01, .nan]   # [rad]; .nan keeps the URDF's limit
  joint_upper: [.nan, .nan, .nan, 0.01, .nan]
  max_joint_step: 0.01          # [rad/frame]
  cylinder_pose: {position: [0, 0, 0], rpy: [0, 0, 0]}   # cylinder in tool0: axis = tool0 z

soft_part:
  cylinder: {radius: 0.03, length: 0.06, layers: 11, nodes_per_layer: 16}   # 176 nodes
  material: {young_modulus: 0.8e6, poisson_ratio: 0.45, density: 1100}    # paper: 18, 0.8, 0.08 MPa
  damping: {mass: 0.1, stiffness: 0.01}
  rotation: polar

probe:                          # probe frame M: centre of the cylinder's last layer, z along the probe
  mass: 0.15
  length: 0.2
  radius: 0.01
  tip: [0, 0, 0.2]
  needle_origin: [0, 0, 0.2]    # the needle leaves the tip along the probe axis (DESIGN.md §2c)
  # Needle guide tilted 40 deg toward the anterior side (probe frame -x is world +z at the
  # insertion pose; DESIGN.md 2c allows a tilted guide). The prostate lies ~30 mm anterior of the
  # rectum axis and the needle reaches 80 mm: on the probe axis the anterior targets need tilts
  # whose wall forces exceed the 5 N cap, and a 15 deg guide reaches them only with the tip pulled
  # back 40-70 mm, to the entry or out of it (planning.max_withdrawal now forbids that). At 40 deg
  # every target is reached with the tip <= 30 mm back from the inserted pose (docs/validation.md).
  needle_direction: [-0.6427876096865393, 0, 0.766044443118978]
  needle_max_depth: 0.08
  collision_samples: 21

patient:
  grid_min: [-0.08, -0.08, -0.06]
  grid_max: [0.12, 0.08, 0.12]
  grid_nodes: [7, 7, 4]         # 196 nodes
  tissue: {young_modulus: 5e3, poisson_ratio: 0.0, density: 1000}   # paper §III: 5 kPa, nu 0
  damping: {mass: 0.1, stiffness: 0.01}
  fixed_sides: [y_min, y_max, z_min, z_max]   # "four of its sides"; entry and cranial faces free
  spring_stiffness: 1e5         # [N/m] per held node
  bed_height: 0.0
  bed_height_min: -0.05
  bed_height_max: 0.05
  prostate_voxel_size: 0.004
  organs:
    - {name: rectum, role: rectum, mesh: ../../../data/meshes/rectum_wall.stl}   # contact surface: the lumen wall, normals into the lumen
    - {name: prostate, role: prostate, mesh: ../../../data/meshes/prostate.stl,
       material: {young_modulus: 1e3, poisson_ratio: 0.3, density: 1000}}
    - {name: bladder, role: bladder, mesh: ../../../data/meshes/bladder.stl}
    - {name: pubic_bone, role: bone, mesh: ../../../data/meshes/pubic_bone.stl,
       material: {young_modulus: 1e9, poisson_ratio: 0.3, density: 1900}}

targets:
  - {name: T1, center: [0.036, 0.01, 0.029], radius: 0.005}

planning:
  insertion_waypoints:          # probe tip poses in P; axis = direction of the probe z axis
    - {position: [-0.10, 0, 0], axis: [1, 0, 0]}   # approach, outside the body
    - {position: [-0.06, 0, 0], axis: [1, 0, 0]}   # at the entry
    - {position: [0.0, 0, 0], axis: [1, 0, 0]}     # inside, under the prostate
  waypoint_step: 0.002          # [m/frame]
  waypoint_step_angle: 0.017453292519943295   # 1 deg [rad/frame]
  insertion_tolerance: 0.001
  insertion_tolerance_angle: 0.017453292519943295
  alignment_tolerance: 1e-4
  insertion_frame_cap: 400
  alignment_frame_cap: 400
  epsilon: 1e-5                 # energy weight; 1e-3 (DESIGN default) leaves a 0.1-0.2 mm bias at the force cap
  w_rot: 0.05                   # [m/rad]
  force_max: 5.0                # [N], cap on the sum of contact forces, every frame
  bed_search: true
  bed_search_evaluations: 12
  rest_velocity_tol: 1e-3       # [rad/s]
  max_withdrawal: 0.04          # [m] the tip stays >= 20 mm inside the entry while aligning
