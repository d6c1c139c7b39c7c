# Several objects occluding one another: a torus knot in front of a bumpy sphere, over a height field.
name: spheres_occlusion
objects:
  - name: knot
    geometry: {type: torus_knot, subdivisions: 3}
    transform: {translate: [0.2, 0.9, 0.9], scale: 0.6, rotate_deg: [20, 0, 0]}
    material: {type: cook_torrance, kd: [0.1, 0.1, 0.1], ks: [1, 1, 1], roughness: 0.2, f0: [0.9, 0.6, 0.3]}
  - name: bumpy
    geometry: {type: bumpy_sphere, radius: 0.8, subdivisions: 4}
    transform: {translate: [0, 0.8, 0]}
    material: {type: ward, kd: [0.2, 0.3, 0.4], ks: [0.3, 0.3, 0.3], alpha_x: 0.1, alpha_y: 0.3}
  - name: terrain
    geometry: {type: heightfield, size: 5, amplitude: 0.15, function: bumps, frequency: 3, subdivisions: 4}
    material: {type: lambert, kd: [0.4, 0.45, 0.3]}
lights:
  - {type: directional, direction: [-0.3, -1, -0.4], irradiance: [3, 3, 3]}
cameras:
  - {position: [0, 1.5, 4], look_at: [0, 0.7, 0], fov_deg: 45}
