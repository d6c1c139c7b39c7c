# Anisotropic probe for the factorisation techniques (survey §6.2.3): a torus whose tangent runs around
# its axis, with an anisotropic Ward material (alpha_x != alpha_y), one point light, no shadows.
name: factor_anisotropic
objects:
  - name: ring
    geometry: {type: torus, major_radius: 0.8, minor_radius: 0.35, subdivisions: 4}
    transform: {rotate_deg: [60, 0, 0]}
    material: {type: ward, kd: [0.15, 0.1, 0.05], ks: [0.5, 0.45, 0.4], alpha_x: 0.12, alpha_y: 0.4}
lights:
  - {type: point, position: [1.5, 2.5, 3], intensity: [15, 15, 15]}
cameras:
  - {position: [0, 0.3, 3.2], look_at: [0, 0, 0], fov_deg: 45}
  - {position: [-2.0, 1.5, 2.0], look_at: [0, 0, 0], fov_deg: 45}
shadows: false
