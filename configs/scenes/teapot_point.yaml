# The Newell teapot on a ground plane under a point light, seen from two cameras.
name: teapot_point
objects:
  - name: teapot
    geometry: {type: teapot, subdivisions: 3}
    transform: {translate: [0, 0.4897, 0]}
    material: {type: blinn_phong, kd: [0.35, 0.2, 0.1], ks: [0.4, 0.4, 0.4], exponent: 60}
  - name: ground
    geometry: {type: plane, size: 6, subdivisions: 2}
    material: {type: blinn_phong, kd: [0.5, 0.5, 0.5], ks: 0.0}   # Lambertian, as a Blinn-Phong without lobe
lights:
  - {type: point, position: [2, 4, 3], intensity: [30, 30, 30]}
cameras:
  - {position: [0, 1.6, 3.2], look_at: [0, 0.45, 0], fov_deg: 40}
  - {position: [2.8, 1.2, 1.6], look_at: [0, 0.45, 0], fov_deg: 40}
shadows: true
