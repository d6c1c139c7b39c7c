# Group "envfit" probe (survey §7.3.6): a brushed (Banks) torus in the studio, unshadowed: banks_env
# drops the self-shadowing term, so the reference has no shadows either (the torus would occlude its
# own inner ring). The studio's main light is in front and above; the third strip lies behind.
name: envfit_banks_torus_studio
objects:
  - name: torus
    geometry: {type: torus, subdivisions: 3, major_radius: 0.6, minor_radius: 0.25}
    transform: {rotate_deg: [55, 0, 15]}
    material: {type: banks, kd: [0.2, 0.12, 0.06], ks: [0.6, 0.6, 0.6], exponent: 30}
lights:
  - type: environment
    map:
      type: studio
      resolution: [256, 128]
      background: [0.05, 0.05, 0.06]
      lights:
        - {direction: [0.6, 0.7, 0.4], size_deg: [30, 20], radiance: [8, 7.6, 7.2]}
        - {direction: [-0.8, 0.2, 0.5], size_deg: [15, 40], radiance: [3, 3.5, 4.5]}
        - {direction: [0.0, -0.3, -1.0], size_deg: [40, 10], radiance: [2, 2, 2]}
cameras:
  - {position: [0, 0.8, 2.6], look_at: [0, 0, 0], fov_deg: 45}
  - {position: [-2.2, 0.6, 1.2], look_at: [0, 0, 0], fov_deg: 45}
shadows: false
