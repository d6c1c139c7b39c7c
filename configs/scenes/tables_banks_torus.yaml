# Probe for heidrich_seidel_banks: a tilted torus of brushed fibres along its UV tangent (which turns
# around the ring, so the highlight is anisotropic) over a Banks ground without a lobe; no shadows.
name: tables_banks_torus
objects:
  - name: torus
    geometry: {type: torus, subdivisions: 4, major_radius: 0.7, minor_radius: 0.28}
    transform: {translate: [0, 0.55, 0], rotate_deg: [55, 0, 15]}
    material: {type: banks, kd: [0.25, 0.15, 0.08], ks: [0.6, 0.6, 0.6], exponent: 40}
  - name: ground
    geometry: {type: plane, size: 5}
    material: {type: banks, kd: [0.4, 0.4, 0.4], ks: 0.0, exponent: 1}
lights:
  - {type: point, position: [1.5, 2.5, 2.0], intensity: [12, 12, 12]}
cameras:
  - {position: [0, 1.3, 2.6], look_at: [0, 0.5, 0], fov_deg: 45}
  - {position: [-2.2, 1.0, 1.4], look_at: [0, 0.5, 0], fov_deg: 45}
shadows: false
