# Isotropic analytic models for the per-vertex techniques (vertex_analytic): a Minnaert torus [56]
# (k = 1.6, darkening at the limb as the survey's moon-like example), an isotropic Ward sphere and a
# Minnaert ground, under a point and a directional light, unshadowed. Sweep the torus's and sphere's
# `subdivisions` for the Gouraud curve.
name: minnaert_torus
objects:
  - name: torus
    geometry: {type: torus, major_radius: 0.6, minor_radius: 0.25, subdivisions: 2}
    transform: {rotate_deg: [60, 0, 0], translate: [-0.35, 0.1, 0]}
    material: {type: minnaert, kd: [0.7, 0.5, 0.3], k: 1.6}
  - name: ball
    geometry: {type: sphere, radius: 0.35, subdivisions: 2}
    transform: {translate: [0.75, -0.15, 0.3]}
    material: {type: ward, kd: [0.2, 0.25, 0.3], ks: [0.3, 0.3, 0.3], alpha_x: 0.2, alpha_y: 0.2}
  - name: ground
    geometry: {type: plane, size: 4, subdivisions: 2}
    transform: {translate: [0, -0.5, 0]}
    material: {type: minnaert, kd: [0.5, 0.5, 0.5], k: 1.2}
lights:
  - {type: point, position: [1.5, 2.5, 2.0], intensity: [12, 12, 12]}
  - {type: directional, direction: [-0.5, -1, -0.3], irradiance: [0.8, 0.8, 1.0]}
cameras:
  - {position: [0, 1.0, 3.0], look_at: [0, -0.1, 0], fov_deg: 45}
  - {position: [2.4, 0.6, 1.8], look_at: [0, -0.1, 0], fov_deg: 45}
shadows: false
