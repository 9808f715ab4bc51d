# expect: patient.tangent_refresh_angle: expected a number in [0, pi) rad, got 4
# a refresh angle past a half turn
format: 1
time_step: 0.01
robot:
  urdf: ../../../../data/robots/arm5.urdf
  base_pose: {position: [-0.9492, 0, -0.514159], rpy: [0, 0, 0]}
  initial_joints: [0, 0, 0, 0, 0]
soft_part:
  material: {young_modulus: 0.8e6, poisson_ratio: 0.45, density: 1100}
probe:
  needle_direction: [0, 0, 1]
patient:
  grid_min: [-0.08, -0.08, -0.06]
  grid_max: [0.12, 0.08, 0.12]
  tissue: {young_modulus: 5e3, poisson_ratio: 0.0}
  bed_height: 0.0
  tangent_refresh_angle: 4
  organs:
    - {name: rectum, role: rectum, mesh: ../meshes/rectum.stl}
    - {name: prostate, role: prostate, mesh: ../meshes/prostate.stl}
targets:
  - {name: t1, center: [0.03, 0, 0.03]}
  - {name: t2, center: [0.02, 0.01, 0.025]}
planning:
  insertion_waypoints:
    - {position: [-0.10, 0, 0]}
    - {position: [0.0, 0, 0]}
  insertion_frame_cap: 400
  force_max: 5.0
