# Probe for heidrich_seidel_ct: homogeneous Cook-Torrance everywhere (a sharp gold sphere, a rough grey
# sphere, a Cook-Torrance ground), lit by a point and a directional light, no shadows (the technique has none).
name: tables_ct_spheres
objects:
  - name: gold
    geometry: {type: sphere, subdivisions: 4, radius: 0.5}
    transform: {translate: [-0.55, 0.5, 0]}
    material: {type: cook_torrance, kd: [0.05, 0.05, 0.05], ks: [1, 1, 1], roughness: 0.05, f0: [1.0, 0.78, 0.34]}
  - name: grey
    geometry: {type: sphere, subdivisions: 4, radius: 0.5}
    transform: {translate: [0.55, 0.5, 0]}
    material: {type: cook_torrance, kd: [0.3, 0.3, 0.35], ks: [0.6, 0.6, 0.6], roughness: 0.3, f0: [0.04, 0.04, 0.04]}
  - name: ground
    geometry: {type: plane, size: 5}
    material: {type: cook_torrance, kd: [0.4, 0.4, 0.4], ks: [0.2, 0.2, 0.2], roughness: 0.5, f0: [0.04, 0.04, 0.04]}
lights:
  - {type: point, position: [1.5, 2.5, 2.0], intensity: [12, 12, 12]}
  - {type: directional, direction: [0.4, -1, -0.3], irradiance: [1.0, 0.9, 0.8]}
cameras:
  - {position: [0, 1.3, 2.6], look_at: [0, 0.45, 0], fov_deg: 45}
  - {position: [2.2, 0.9, 1.4], look_at: [0, 0.45, 0], fov_deg: 45}
shadows: false
