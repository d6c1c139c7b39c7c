# The §7.1-7.3 sweep's teapot (configs/sweeps/envmap_static.yaml sweeps its material and its map): alone
# under an environment, shadows off (the prefiltered-map techniques claim no self-shadowing).
name: static_teapot
objects:
  - name: teapot
    geometry: {type: teapot, subdivisions: 3}
    transform: {}
    material: {type: cook_torrance, kd: [0.05, 0.05, 0.05], ks: [1, 1, 1], roughness: 0.2, f0: [0.95, 0.64, 0.54]}
lights:
  - type: environment
    map: {type: sky, sun_elevation_deg: 35, sun_azimuth_deg: 40, sun_radius_deg: 3, sun_radiance: [300, 290, 260],
          turbidity: 3, resolution: [256, 128]}
cameras:
  - {position: [0, 1.0, 3.2], look_at: [0, 0, 0], fov_deg: 40}
  - {position: [-2.6, 0.4, 1.9], look_at: [0, 0, 0], fov_deg: 40}
shadows: false
