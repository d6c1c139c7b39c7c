# Probe for the horizon group (§6.4.2): a displaced height field of Gaussian bumps under a low,
# grazing directional light (elevation ~17 degrees), so that bumps cast long shadows onto each other.
# The reference traces the real displaced mesh (Embree shadow rays): the exact truth for horizon maps.
name: heightfield_grazing
objects:
  - name: terrain
    geometry: {type: heightfield, size: 2.0, amplitude: 0.18, function: bumps, frequency: 4.0, seed: 1, subdivisions: 4}
    material: {type: blinn_phong, kd: [0.6, 0.55, 0.5], ks: [0.2, 0.2, 0.2], exponent: 30}
lights:
  - {type: directional, direction: [-0.9, -0.3, 0.35], irradiance: [3.0, 3.0, 3.0]}
cameras:
  - {position: [0.0, 2.2, 1.6], look_at: [0, 0, 0], fov_deg: 50}
  - {position: [1.6, 1.8, -1.2], look_at: [0, 0, 0], fov_deg: 50}
shadows: true
bounces: 0
