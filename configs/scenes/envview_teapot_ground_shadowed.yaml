# Group "envview" shadowed scene (cabral_rsibr, latta_kolb claim no self-shadowing): the glossy teapot
# on a diffuse ground under the sun-and-sky map WITH shadows, to show what the techniques miss.
name: envview_teapot_ground_shadowed
objects:
  - name: teapot
    geometry: {type: teapot, subdivisions: 3}
    material: {type: cook_torrance, kd: [0.12, 0.08, 0.05], ks: [0.7, 0.7, 0.7], roughness: 0.3, f0: [0.9, 0.9, 0.9]}
  - name: ground
    geometry: {type: plane, size: 5}
    transform: {translate: [0, -0.49, 0]}
    material: {type: lambert, kd: [0.5, 0.5, 0.5]}
lights:
  - type: environment
    map: {type: sky, sun_elevation_deg: 40, sun_azimuth_deg: 30, sun_radius_deg: 3, sun_radiance: [300, 285, 255], resolution: [256, 128]}
cameras:
  - {position: [0, 1.6, 3.2], look_at: [0, 0, 0], fov_deg: 45}
  - {position: [2.8, 1.2, 1.6], look_at: [0, 0, 0], fov_deg: 45}
shadows: true
