# The section-L material probe: a lone teapot under two point lights, no shadows (the local-shading
# techniques claim none; configs/sweeps/local.yaml sweeps its material through Blinn-Phong,
# Cook-Torrance, Ward, Banks and Lafortune).
name: local_teapot
objects:
  - name: teapot
    geometry: {type: teapot, subdivisions: 3}
    material: {type: blinn_phong, kd: [0.3, 0.18, 0.1], ks: [0.5, 0.5, 0.5], exponent: 60}
lights:
  - {type: point, position: [2, 3.5, 3], intensity: [25, 25, 25]}
  - {type: point, position: [-3, 1.0, 1.5], intensity: [8, 9, 12]}
cameras:
  - {position: [0, 1.2, 3.2], look_at: [0, 0, 0], fov_deg: 40}
  - {position: [2.8, 0.8, 1.6], look_at: [0, 0, 0], fov_deg: 40}
shadows: false
