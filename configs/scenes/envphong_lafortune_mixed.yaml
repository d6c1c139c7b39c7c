# Levels probe of mcallister_lafortune_env: three objects whose (anisotropic) Lafortune lobes have
# exponents 5, 25 and 200, so that levels geometric between 5 and 200 hit the ends exactly and must
# interpolate (in log N) for 25 (levels 2, 3, 5, 9 are nested). Studio map, no shadows.
name: envphong_lafortune_mixed
objects:
  - name: wide
    geometry: {type: sphere, radius: 0.55, subdivisions: 4}
    transform: {translate: [-1.2, 0, 0]}
    material: {type: lafortune, kd: [0.1, 0.05, 0.02], lobes: [{rho: [0.8, 0.8, 0.8], c: [-1.0, -0.8, 1.0], n: 5}]}
  - name: middle
    geometry: {type: sphere, radius: 0.55, subdivisions: 4}
    material: {type: lafortune, kd: [0.05, 0.1, 0.05], lobes: [{rho: [0.9, 0.9, 0.9], c: [-1.0, -0.8, 1.0], n: 25}]}
  - name: sharp
    geometry: {type: sphere, radius: 0.55, subdivisions: 4}
    transform: {translate: [1.2, 0, 0]}
    material: {type: lafortune, kd: [0.02, 0.05, 0.1], lobes: [{rho: [0.9, 0.9, 0.9], c: [-1.0, -0.8, 1.0], n: 200}]}
lights:
  - type: environment
    map:
      type: studio
      resolution: [256, 128]
      background: [0.05, 0.05, 0.06]
      lights:
        - {direction: [0.5, 0.8, 0.4], size_deg: [30, 15], radiance: [6, 6, 5.5]}
        - {direction: [-0.7, 0.2, 0.6], size_deg: [12, 40], radiance: [2, 2.5, 3]}
cameras:
  - {position: [0, 0.5, 3.6], look_at: [0, 0, 0], fov_deg: 45}
  - {position: [1.5, 1.8, 2.8], look_at: [0, 0, 0], fov_deg: 45}
shadows: false
