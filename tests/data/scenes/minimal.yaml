# Only the required fields; everything else takes the defaults of DESIGN.md §2c/§4.
format: 1
robot:
  urdf: ../../../data/robots/arm5.urdf
patient:
  organs:
    - {name: rectum, role: rectum, mesh: meshes/rectum.stl}
targets_file: meshes/targets.json
planning:
  insertion_waypoints:
    - {position: [-0.10, 0, 0]}
    - {position: [0.0, 0, 0]}
