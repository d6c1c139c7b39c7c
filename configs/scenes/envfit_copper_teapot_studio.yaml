# Group "envfit" probe (survey §7.3.4, Fig. 17: "copper teapot reflecting environment"): a Cook-Torrance
# copper teapot in the studio, unshadowed (kautz_mccool_iso claims no self-shadowing); the twin
# envfit_copper_teapot_studio_shadowed shows what it misses (spout, handle, lid occlusion).
name: envfit_copper_teapot_studio
objects:
  - name: teapot
    geometry: {type: teapot, subdivisions: 3}
    material: {type: cook_torrance, kd: [0.02, 0.01, 0.01], ks: [1, 1, 1], roughness: 0.25, f0: [0.95, 0.64, 0.54]}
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
  - {position: [0, 1.0, 3.0], look_at: [0, 0.1, 0], fov_deg: 40}
  - {position: [-2.4, 0.8, 1.6], look_at: [0, 0.1, 0], fov_deg: 40}
shadows: false
