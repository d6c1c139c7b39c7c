# Probe for heightfield_interreflection (§6.4.3): a deep Lambertian height field (kd 0.8) under a low
# directional light, with the reference's one bounce (bounces: 1) inside the real displaced mesh, so
# that valleys in shadow are lit only by light reflected from the sunlit slopes.
name: heightfield_bounce
objects:
  - name: terrain
    geometry: {type: heightfield, size: 2.0, amplitude: 0.3, function: bumps, frequency: 4.0, seed: 1, subdivisions: 4}
    material: {type: lambert, kd: [0.8, 0.8, 0.8]}
lights:
  - {type: directional, direction: [-0.8, -0.45, 0.3], irradiance: [3.0, 3.0, 3.0]}
cameras:
  - {position: [0.0, 2.2, 1.6], look_at: [0, 0, 0], fov_deg: 50}
  - {position: [1.6, 1.8, -1.2], look_at: [0, 0, 0], fov_deg: 50}
shadows: true
bounces: 1
