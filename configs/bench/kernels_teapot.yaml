# The kernel benchmark's scene: a Blinn-Phong teapot on a Blinn-Phong ground, a point and a
# directional light, no shadows (the scene every real-time kernel and pyrender's GLSL pass can shade).
name: kernels_teapot
objects:
  - name: teapot
    geometry: {type: teapot, subdivisions: 3}
    transform: {translate: [0, 0.4897, 0]}
    material: {type: blinn_phong, kd: [0.35, 0.2, 0.1], ks: [0.4, 0.4, 0.4], exponent: 60}
  - name: ground
    geometry: {type: plane, size: 6, subdivisions: 2}
    material: {type: blinn_phong, kd: [0.5, 0.5, 0.5], ks: 0.05, exponent: 8}
lights:
  - {type: point, position: [2, 4, 3], intensity: [30, 30, 30]}
  - {type: directional, direction: [0.3, -1, -0.2], irradiance: [1.0, 0.8, 0.6]}
cameras:
  - {position: [0, 1.6, 3.2], look_at: [0, 0.45, 0], fov_deg: 40}
shadows: false
