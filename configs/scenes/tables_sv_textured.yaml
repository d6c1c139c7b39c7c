# Probe for kautz_seidel_sv: shift-variant, anisotropic and bumped analytic BRDFs under a point light:
# a torus of Ashikhmin-Shirley with checker-textured n_u, n_v and R_d; a Ward sphere with a
# tangent-space normal map; a two-lobe Lafortune sphere; a Lambertian ground. No shadows.
name: tables_sv_textured
objects:
  - name: torus
    geometry: {type: torus, subdivisions: 4, major_radius: 0.55, minor_radius: 0.22}
    transform: {translate: [0, 0.5, -0.3], rotate_deg: [60, 0, 0]}
    material:
      type: ashikhmin_shirley
      rd: {type: checker, values: [[0.5, 0.12, 0.1], [0.1, 0.15, 0.5]], tiling: [8, 4]}
      rs: [0.3, 0.3, 0.3]
      nu: {type: checker, values: [10, 200], tiling: [4, 4]}
      nv: {type: checker, values: [400, 30], tiling: [6, 2]}
  - name: ward
    geometry: {type: sphere, subdivisions: 4, radius: 0.35}
    transform: {translate: [-0.8, 0.35, 0.45]}
    material:
      type: ward
      kd: [0.2, 0.3, 0.4]
      ks: [0.3, 0.3, 0.3]
      alpha_x: 0.08
      alpha_y: 0.3
      normal_map: {type: checker, values: [[0.62, 0.5, 0.95], [0.5, 0.38, 0.95]], tiling: [12, 6]}
  - name: lafortune
    geometry: {type: sphere, subdivisions: 4, radius: 0.35}
    transform: {translate: [0.8, 0.35, 0.45]}
    material:
      type: lafortune
      kd: [0.15, 0.15, 0.15]
      lobes:
        - {rho: [0.6, 0.5, 0.4], c: [-1.02, -1.02, 0.95], n: 25}
        - {rho: [0.1, 0.1, 0.1], c: [-0.6, -0.6, 1.05], n: 4}
  - name: ground
    geometry: {type: plane, size: 5}
    material: {type: lambert, kd: [0.4, 0.4, 0.4]}
lights:
  - {type: point, position: [1.5, 2.5, 2.0], intensity: [12, 12, 12]}
cameras:
  - {position: [0, 1.3, 2.6], look_at: [0, 0.4, 0], fov_deg: 45}
  - {position: [2.0, 1.0, 1.6], look_at: [0, 0.4, 0], fov_deg: 45}
shadows: false
