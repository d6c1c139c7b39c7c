# The section-L material probe on displaced geometry: a bumpy sphere under two point lights, no shadows
# (configs/sweeps/local.yaml sweeps its material as on local_teapot).
name: local_bumpy_sphere
objects:
  - name: bumpy
    geometry: {type: bumpy_sphere, radius: 0.8, subdivisions: 4}
    material: {type: blinn_phong, kd: [0.2, 0.25, 0.35], ks: [0.5, 0.5, 0.5], exponent: 60}
lights:
  - {type: point, position: [2, 3, 3], intensity: [20, 20, 20]}
  - {type: point, position: [-2.5, -0.5, 2], intensity: [6, 6, 8]}
cameras:
  - {position: [0, 0.6, 3.0], look_at: [0, 0, 0], fov_deg: 40}
  - {position: [-2.4, 1.2, 1.6], look_at: [0, 0, 0], fov_deg: 40}
shadows: false
