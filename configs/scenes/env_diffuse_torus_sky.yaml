# Group "envspec" probe (survey §7.3.2): a Lambertian torus under sun and sky. The torus is not convex:
# with shadows: false (this file) the irradiance map is exact up to its resolution; the shadowed twin
# env_diffuse_torus_sky_shadowed shows the self-occlusion the technique misses (the inner ring).
name: env_diffuse_torus_sky
objects:
  - name: torus
    geometry: {type: torus, major_radius: 0.6, minor_radius: 0.25, subdivisions: 3}
    transform: {rotate_deg: [60, 0, 0]}
    material: {type: lambert, kd: [0.6, 0.6, 0.6]}
lights:
  - type: environment
    map: {type: sky, sun_elevation_deg: 30, sun_azimuth_deg: 40, sun_radius_deg: 3,
          sun_radiance: [300, 290, 260], turbidity: 3, resolution: [512, 256]}
    rotate_deg: 20
cameras:
  - {position: [0, 1.0, 3.0], look_at: [0, 0, 0], fov_deg: 40}
  - {position: [2.4, 0.6, 1.8], look_at: [0, 0, 0], fov_deg: 40}
shadows: false
