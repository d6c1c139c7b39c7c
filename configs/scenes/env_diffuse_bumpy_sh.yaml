# Group "envspec" probe (survey §7.3.2): a bumpy (displaced) Lambertian sphere under a random
# band-limited (3-band SH) environment, unshadowed: irradiance varies smoothly with the normal, the
# normals vary fast over the surface.
name: env_diffuse_bumpy_sh
objects:
  - name: bumpy
    geometry: {type: bumpy_sphere, radius: 0.8, subdivisions: 4}
    material: {type: lambert, kd: [0.7, 0.7, 0.7]}
lights:
  - type: environment
    map: {type: sh_random, bands: 3, seed: 3, scale: 1.0, resolution: [128, 64]}
cameras:
  - {position: [0, 0.6, 3.0], look_at: [0, 0, 0], fov_deg: 40}
  - {position: [-2.4, 1.2, 1.6], look_at: [0, 0, 0], fov_deg: 40}
shadows: false
