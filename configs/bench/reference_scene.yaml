# The reference benchmark's scene: a glossy sphere and a diffuse one on a ground plane, under a sky
# (written to EXR for Mitsuba) and a point light, with shadows. Models both renderers have.
name: reference_scene
objects:
  - name: glossy
    geometry: {type: sphere, radius: 0.6, subdivisions: 4}
    transform: {translate: [-0.5, 0.6, 0]}
    material: {type: cook_torrance, kd: [0.2, 0.1, 0.05], ks: [0.6, 0.6, 0.6], roughness: 0.15, f0: [1, 1, 1]}
  - name: matte
    geometry: {type: sphere, radius: 0.45, subdivisions: 4}
    transform: {translate: [0.7, 0.45, 0.3]}
    material: {type: lambert, kd: [0.3, 0.5, 0.7]}
  - name: ground
    geometry: {type: plane, size: 6}
    material: {type: lambert, kd: [0.5, 0.5, 0.5]}
lights:
  - {type: environment, map: {type: sky, resolution: [256, 128], sun_radius_deg: 3, sun_radiance: [300, 280, 250]}}
  - {type: point, position: [2, 3, 2], intensity: [8, 8, 8]}
cameras:
  - {position: [0, 1.4, 3.2], look_at: [0, 0.45, 0], fov_deg: 40}
shadows: true
