# The shadowed twin of env_mirror_teapot_sky: the reference sees the teapot in its own reflection (spout, handle, lid),
# where env_specular sees the sky: the self-occlusion it misses.
name: env_mirror_teapot_sky_shadowed
objects:
  - name: teapot
    geometry: {type: teapot, subdivisions: 3}
    material: {type: mirror, ks: [0.9, 0.85, 0.8]}
lights:
  - type: environment
    map: {type: sky, sun_elevation_deg: 30, sun_azimuth_deg: 40, sun_radius_deg: 3,
          sun_radiance: [300, 290, 260], turbidity: 3, resolution: [512, 256]}
    rotate_deg: 20
cameras:
  - {position: [0, 1.0, 3.0], look_at: [0, 0.1, 0], fov_deg: 40}
  - {position: [2.6, 0.6, 1.6], look_at: [0, 0.1, 0], fov_deg: 40}
shadows: true
