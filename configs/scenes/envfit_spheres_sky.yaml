# Group "envfit" probe (survey §7.3.4, Fig. 17): a copper Cook-Torrance sphere and a Blinn-Phong sphere
# under sun and sky, unshadowed (convex spheres apart: nothing to shadow; kautz_mccool_iso claims no
# self-shadowing). The lat-long map is 256 x 128 to keep prefiltering cheap in CI.
name: envfit_spheres_sky
objects:
  - name: copper
    geometry: {type: sphere, radius: 0.6, subdivisions: 4}
    transform: {translate: [-0.7, 0, 0]}
    material: {type: cook_torrance, kd: [0.0, 0.0, 0.0], ks: [1, 1, 1], roughness: 0.2, f0: [0.95, 0.64, 0.54]}
  - name: plastic
    geometry: {type: sphere, radius: 0.6, subdivisions: 4}
    transform: {translate: [0.7, 0, 0]}
    material: {type: blinn_phong, kd: [0.1, 0.25, 0.4], ks: [0.5, 0.5, 0.5], exponent: 60}
lights:
  - type: environment
    map: {type: sky, sun_elevation_deg: 35, sun_azimuth_deg: 40, sun_radius_deg: 4,
          sun_radiance: [60, 58, 52], turbidity: 3, resolution: [256, 128]}
    rotate_deg: 20
cameras:
  - {position: [0, 0.5, 3.2], look_at: [0, 0, 0], fov_deg: 45}
  - {position: [2.2, 1.0, 2.2], look_at: [0, 0, 0], fov_deg: 45}
shadows: false
