# Probe for the factorisation techniques (separable_svd, homomorphic_factorization; survey §6.2.3):
# two homogeneous glossy spheres (Cook-Torrance and Blinn-Phong) under a point and a directional light,
# no shadows (the techniques cast none), two cameras.
name: factor_glossy_spheres
objects:
  - name: metal
    geometry: {type: sphere, radius: 0.6, subdivisions: 4}
    transform: {translate: [-0.7, 0, 0]}
    material: {type: cook_torrance, kd: [0.1, 0.08, 0.05], ks: [0.8, 0.7, 0.5], roughness: 0.3, f0: [0.9, 0.9, 0.9]}
  - name: plastic
    geometry: {type: sphere, radius: 0.6, subdivisions: 4}
    transform: {translate: [0.7, 0, 0]}
    material: {type: blinn_phong, kd: [0.1, 0.25, 0.4], ks: [0.5, 0.5, 0.5], exponent: 40}
lights:
  - {type: point, position: [2, 2.5, 3], intensity: [12, 12, 12]}
  - {type: directional, direction: [0.4, -0.3, -1], irradiance: [0.6, 0.5, 0.4]}
cameras:
  - {position: [0, 0.4, 3.2], look_at: [0, 0, 0], fov_deg: 45}
  - {position: [2.2, 1.0, 2.2], look_at: [0, 0, 0], fov_deg: 45}
shadows: false
