# A Lambertian corner (floor and back wall) with a sphere and a box-like torus knot, under a point
# light: the probe scene of vertex_interreflection (direct light with shadows plus one bounce).
name: diffuse_corner
objects:
  - name: floor
    geometry: {type: plane, size: 3, subdivisions: 4}
    transform: {translate: [0, -0.5, 0]}
    material: {type: lambert, kd: [0.7, 0.7, 0.7]}
  - name: wall
    geometry: {type: plane, size: 3, subdivisions: 4}
    transform: {rotate_deg: [90, 0, 0], translate: [0, 1.0, -1.0]}
    material: {type: lambert, kd: [0.8, 0.3, 0.2]}
  - name: ball
    geometry: {type: sphere, radius: 0.45, subdivisions: 3}
    transform: {translate: [0.2, -0.05, -0.2]}
    material: {type: lambert, kd: [0.3, 0.6, 0.8]}
lights:
  - {type: point, position: [1.2, 1.8, 1.5], intensity: [8, 8, 8]}
cameras:
  - {position: [0, 0.6, 3.0], look_at: [0, 0.0, -0.3], fov_deg: 45}
  - {position: [1.8, 0.9, 2.2], look_at: [0, 0.0, -0.3], fov_deg: 45}
shadows: true
bounces: 1
