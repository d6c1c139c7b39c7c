# Group "envview" probe (cabral_rsibr, latta_kolb; survey §7.3.5): a lone glossy Cook-Torrance teapot
# under the procedural sun-and-sky map, no shadows (the techniques claim no self-shadowing).
name: envview_teapot_sky
objects:
  - name: teapot
    geometry: {type: teapot, subdivisions: 3}
    material: {type: cook_torrance, kd: [0.12, 0.08, 0.05], ks: [0.7, 0.7, 0.7], roughness: 0.3, f0: [0.9, 0.9, 0.9]}
lights:
  - type: environment
    map: {type: sky, sun_elevation_deg: 40, sun_azimuth_deg: 30, sun_radius_deg: 3, sun_radiance: [300, 285, 255], resolution: [256, 128]}
cameras:
  - {position: [0, 1.2, 3.2], look_at: [0, 0, 0], fov_deg: 40}
  - {position: [2.8, 0.8, 1.6], look_at: [0, 0, 0], fov_deg: 40}
shadows: false
