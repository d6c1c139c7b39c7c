# Shadow probe (shadow_map, shadow_volume): a teapot, a sphere and a torus knot over a ground plane,
# lit by one directional light (the sun), so that casters shadow the ground, each other and themselves.
name: shadow_probe_sun
objects:
  - name: teapot
    geometry: {type: teapot, subdivisions: 2}
    transform: {translate: [-0.4, 0.0, 0.0]}
    material: {type: blinn_phong, kd: [0.5, 0.3, 0.2], ks: [0.3, 0.3, 0.3], exponent: 40}
  - name: ball
    geometry: {type: sphere, radius: 0.35, subdivisions: 3}
    transform: {translate: [0.75, -0.14, 0.55]}
    material: {type: lambert, kd: [0.3, 0.5, 0.6]}
  - name: knot
    geometry: {type: torus_knot, subdivisions: 2}
    transform: {translate: [0.7, 0.35, -0.7], scale: 0.45}
    material: {type: cook_torrance, kd: [0.2, 0.2, 0.2], ks: [0.6, 0.6, 0.6], roughness: 0.3, f0: [0.9, 0.7, 0.4]}
  - name: ground
    geometry: {type: plane, size: 5}
    transform: {translate: [0, -0.49, 0]}
    material: {type: lambert, kd: [0.6, 0.6, 0.6]}
lights:
  - {type: directional, direction: [-0.45, -1.0, -0.3], irradiance: [2.5, 2.5, 2.5]}
cameras:
  - {position: [0, 1.6, 3.2], look_at: [0.1, -0.1, 0], fov_deg: 45}
  - {position: [2.8, 1.2, 1.2], look_at: [0.1, -0.1, 0], fov_deg: 45}
shadows: true
bounces: 0
