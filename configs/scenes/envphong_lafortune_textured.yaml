# Shift-variant probe of mcallister_lafortune_env: a sphere whose Lafortune lobe exponent and albedo
# are checker textures (exponents 6 and 150: the levels interpolate between them), under a sun-and-sky
# map, no shadows.
name: envphong_lafortune_textured
objects:
  - name: ball
    geometry: {type: sphere, radius: 1.0, subdivisions: 4}
    material:
      type: lafortune
      kd: {type: checker, values: [[0.3, 0.15, 0.05], [0.05, 0.1, 0.3]], tiling: [8, 4]}
      lobes:
        - rho: {type: checker, values: [[0.5, 0.5, 0.5], [0.8, 0.8, 0.8]], tiling: [8, 4]}
          c: [-1.0, -1.0, 1.0]
          n: {type: checker, values: [6, 150], tiling: [4, 2]}
lights:
  - type: environment
    map: {type: sky, sun_elevation_deg: 40, sun_azimuth_deg: 30, sun_radius_deg: 4, sun_radiance: [300, 290, 270], resolution: [256, 128]}
cameras:
  - {position: [0, 0.8, 3.2], look_at: [0, 0, 0], fov_deg: 40}
  - {position: [2.6, -0.4, 1.8], look_at: [0, 0, 0], fov_deg: 40}
shadows: false
