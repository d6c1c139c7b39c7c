# The shadowed scene of the envphong group: a Phong sphere resting on a Phong ground plane under a
# sun-and-sky map, shadows on. env_phong and mcallister_lafortune_env claim no self-shadowing: the
# ground under and behind the sphere shows what they miss.
name: envphong_shadowed
objects:
  - name: ball
    geometry: {type: sphere, radius: 0.6, subdivisions: 4}
    material: {type: phong, kd: [0.3, 0.15, 0.1], ks: [0.5, 0.5, 0.5], exponent: 30}
  - name: ground
    geometry: {type: plane, size: 6}
    transform: {translate: [0, -0.6, 0]}
    material: {type: phong, kd: [0.5, 0.5, 0.5], ks: [0.1, 0.1, 0.1], exponent: 10}
lights:
  - type: environment
    map: {type: sky, sun_elevation_deg: 35, sun_azimuth_deg: 45, sun_radius_deg: 3, sun_radiance: [400, 380, 350], resolution: [256, 128]}
cameras:
  - {position: [0, 1.4, 3.2], look_at: [0, -0.2, 0], fov_deg: 45}
  - {position: [-2.6, 1.0, 2.0], look_at: [0, -0.2, 0], fov_deg: 45}
shadows: true
