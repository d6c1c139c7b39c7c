# A sphere with a shift-variant, partly anisotropic Ward material (checkers of colour and of alpha_x
# over the sphere's UVs), under a point and a directional light: the probe of mcallister_sbrdf.
name: sbrdf_sphere
objects:
  - name: ball
    geometry: {type: sphere, radius: 1.0, subdivisions: 4}
    material:
      type: ward
      kd: {type: checker, values: [[0.45, 0.2, 0.1], [0.1, 0.25, 0.45]], tiling: [8, 4]}
      ks: [0.25, 0.25, 0.25]
      alpha_x: {type: checker, values: [0.15, 0.45], tiling: [8, 4]}
      alpha_y: 0.15
lights:
  - {type: point, position: [2.5, 2.0, 3.0], intensity: [20, 20, 20]}
  - {type: directional, direction: [0.6, -0.3, -0.7], irradiance: [1.0, 0.9, 0.8]}
cameras:
  - {position: [0, 0.8, 3.2], look_at: [0, 0, 0], fov_deg: 40}
  - {position: [2.6, -0.4, 1.8], look_at: [0, 0, 0], fov_deg: 40}
shadows: true
