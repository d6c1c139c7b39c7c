# Group "envspec" probe (survey §7.3.1): a mirror teapot in a studio (three rectangular area lights over
# a dim background): sharp-edged features that show each parameterisation's resampling and
# interpolation. Unshadowed.
name: env_mirror_teapot_studio
objects:
  - name: teapot
    geometry: {type: teapot, subdivisions: 3}
    material: {type: mirror, ks: [0.9, 0.9, 0.9]}
lights:
  - type: environment
    map:
      type: studio
      resolution: [512, 256]
      background: [0.05, 0.05, 0.06]
      lights:
        - {direction: [0.6, 0.7, 0.4], size_deg: [30, 20], radiance: [20, 19, 18]}
        - {direction: [-0.8, 0.2, 0.5], size_deg: [15, 40], radiance: [6, 7, 9]}
        - {direction: [0.0, -0.3, -1.0], size_deg: [40, 10], radiance: [4, 4, 4]}
cameras:
  - {position: [0, 0.8, 3.0], look_at: [0, 0, 0], fov_deg: 40}
  - {position: [-2.6, 0.3, 1.4], look_at: [0, 0, 0], fov_deg: 40}
shadows: false
