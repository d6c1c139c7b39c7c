# Group "envspec" probe (survey §7.3.1): a mirror sphere under the Preetham sun and sky, unshadowed
# (env_specular claims no self-occlusion; a convex sphere has none anyway). Two cameras, one looking
# down from above the horizon, one from the side, so the reflection covers sky, sun and the dark
# lower hemisphere. The sun is moderate (radius 3 deg) so a relMSE is not all sun rim.
name: env_mirror_sphere_sky
objects:
  - name: ball
    geometry: {type: sphere, radius: 0.8, subdivisions: 5}
    material: {type: mirror, ks: [0.9, 0.9, 0.9]}
lights:
  - type: environment
    map: {type: sky, sun_elevation_deg: 30, sun_azimuth_deg: 40, sun_radius_deg: 3,
          sun_radiance: [300, 290, 260], turbidity: 3, resolution: [512, 256]}
    rotate_deg: 20
cameras:
  - {position: [0, 0.8, 3.0], look_at: [0, 0, 0], fov_deg: 40}
  - {position: [-2.6, 0.3, 1.4], look_at: [0, 0, 0], fov_deg: 40}
shadows: false
