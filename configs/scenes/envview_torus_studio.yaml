# Group "envview" probe (cabral_rsibr, latta_kolb; survey §7.3.5): a glossy Cook-Torrance torus under a
# procedural studio map (two softboxes and a rim light over a dim background), no shadows.
name: envview_torus_studio
objects:
  - name: torus
    geometry: {type: torus, major_radius: 0.8, minor_radius: 0.3, subdivisions: 4}
    transform: {rotate_deg: [60, 0, 0]}
    material: {type: cook_torrance, kd: [0.08, 0.1, 0.14], ks: [0.8, 0.8, 0.8], roughness: 0.25, f0: [0.95, 0.9, 0.8]}
lights:
  - type: environment
    map:
      type: studio
      lights:
        - {direction: [0.6, 0.7, 0.4], size_deg: [40, 25], radiance: [12, 12, 11]}
        - {direction: [-0.8, 0.3, 0.5], size_deg: [20, 40], radiance: [5, 5.5, 6]}
        - {direction: [0.0, 0.2, -1.0], size_deg: [60, 10], radiance: [8, 8, 8]}
      background: [0.05, 0.05, 0.06]
      resolution: [256, 128]
cameras:
  - {position: [0, 1.0, 3.2], look_at: [0, 0, 0], fov_deg: 40}
  - {position: [-2.6, 0.4, 1.9], look_at: [0, 0, 0], fov_deg: 40}
shadows: false
