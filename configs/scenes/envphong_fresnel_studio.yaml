# Probe of env_phong's Fresnel variant (Eq. 23): phong_fresnel sphere and torus under a studio map,
# no shadows (the technique claims none).
name: envphong_fresnel_studio
objects:
  - name: ball
    geometry: {type: sphere, radius: 0.8, subdivisions: 4}
    transform: {translate: [-0.45, 0, 0]}
    material: {type: phong_fresnel, kd: [0.4, 0.2, 0.1], ks: [0.9, 0.9, 0.9], exponent: 40, f0: [0.05, 0.05, 0.05]}
  - name: ring
    geometry: {type: torus, major_radius: 0.5, minor_radius: 0.2}
    transform: {translate: [0.9, 0, 0], rotate_deg: [60, 0, 0]}
    material: {type: phong_fresnel, kd: [0.1, 0.2, 0.4], ks: [0.9, 0.9, 0.9], exponent: 200, f0: [0.1, 0.1, 0.1]}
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
  - {position: [0, 0.6, 3.2], look_at: [0.2, 0, 0], fov_deg: 45}
  - {position: [2.4, 1.2, 2.0], look_at: [0.2, 0, 0], fov_deg: 45}
shadows: false
