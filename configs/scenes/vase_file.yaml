# A mesh read from a file (with its own normals and UVs), textured with a checkerboard.
name: vase_file
objects:
  - name: vase
    geometry: {type: file, path: ../meshes/vase.obj}
    transform: {translate: [0, 0.8, 0]}
    material:
      type: blinn_phong
      kd: {type: checker, values: [[0.6, 0.2, 0.1], [0.1, 0.3, 0.6]], tiling: [8, 4]}
      ks: 0.3
      exponent: 40
  - name: ground
    geometry: {type: plane, size: 4}
    material: {type: blinn_phong, kd: 0.4, ks: 0.0}
lights:
  - {type: point, position: [1.5, 3, 2], intensity: 20}
cameras:
  - {position: [0, 1.4, 3.0], look_at: [0, 0.7, 0], fov_deg: 40}
