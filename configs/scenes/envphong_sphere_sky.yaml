# Probe of env_phong (plain variant): a glossy Phong sphere and torus under a sun-and-sky map,
# no shadows (env_phong claims no self-shadowing). Shared with the sweep configs/sweeps/envmap_envphong.yaml.
name: envphong_sphere_sky
objects:
  - name: ball
    geometry: {type: sphere, radius: 0.8, subdivisions: 4}
    transform: {translate: [-0.45, 0, 0]}
    material: {type: phong, kd: [0.25, 0.15, 0.1], ks: [0.6, 0.6, 0.6], exponent: 30}
  - name: ring
    geometry: {type: torus, major_radius: 0.5, minor_radius: 0.2}
    transform: {translate: [0.9, 0, 0], rotate_deg: [60, 0, 0]}
    material: {type: phong, kd: [0.1, 0.2, 0.3], ks: [0.5, 0.5, 0.5], exponent: 100}
lights:
  - type: environment
    map: {type: sky, sun_elevation_deg: 35, sun_azimuth_deg: 45, sun_radius_deg: 3, sun_radiance: [400, 380, 350], resolution: [256, 128]}
cameras:
  - {position: [0, 0.6, 3.2], look_at: [0.2, 0, 0], fov_deg: 45}
  - {position: [2.4, 1.2, 2.0], look_at: [0.2, 0, 0], fov_deg: 45}
shadows: false
