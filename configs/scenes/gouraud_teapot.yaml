# A sharp Blinn-Phong highlight on the Newell teapot over a Lambertian ground (a Blinn-Phong without
# lobe), unshadowed: the probe of opengl_gouraud (§6.1), whose error is interpolation alone. Sweep the
# teapot's `subdivisions` (0..4) and its `exponent` for the Gouraud curve.
name: gouraud_teapot
objects:
  - name: teapot
    geometry: {type: teapot, subdivisions: 2}
    material: {type: blinn_phong, kd: [0.3, 0.15, 0.08], ks: [0.5, 0.5, 0.5], exponent: 100}
  - name: ground
    geometry: {type: plane, size: 5, subdivisions: 1}
    transform: {translate: [0, -0.49, 0]}
    material: {type: blinn_phong, kd: [0.5, 0.5, 0.5], ks: 0.0, exponent: 1}
lights:
  - {type: point, position: [2, 3, 2], intensity: [20, 20, 20]}
  - {type: directional, direction: [0.3, -1, -0.2], irradiance: [0.8, 0.7, 0.6]}
cameras:
  - {position: [0, 1.2, 3], look_at: [0, 0, 0], fov_deg: 45}
  - {position: [2.5, 0.8, 1.5], look_at: [0, 0, 0], fov_deg: 45}
shadows: false
