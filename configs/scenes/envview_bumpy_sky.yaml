# Group "envview" probe (cabral_rsibr, latta_kolb; survey §7.3.5): a displaced ("bumpy") sphere with an
# isotropic Ward material under the sun-and-sky map, no shadows: many normals per view.
name: envview_bumpy_sky
objects:
  - name: bumpy
    geometry: {type: bumpy_sphere, radius: 0.9, amplitude: 0.06, frequency: 5, subdivisions: 5}
    material: {type: ward, kd: [0.1, 0.1, 0.1], ks: [0.35, 0.3, 0.25], alpha_x: 0.2, alpha_y: 0.2}
lights:
  - type: environment
    map: {type: sky, sun_elevation_deg: 25, sun_azimuth_deg: -60, sun_radius_deg: 3, sun_radiance: [300, 285, 255], resolution: [256, 128]}
cameras:
  - {position: [0, 0.8, 3.2], look_at: [0, 0, 0], fov_deg: 40}
  - {position: [2.5, 1.5, -1.6], look_at: [0, 0, 0], fov_deg: 40}
shadows: false
