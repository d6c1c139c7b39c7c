# Group "envspec" probe (survey §7.3.2): a Lambertian sphere in the studio, unshadowed (a convex
# sphere cannot shadow itself; the irradiance map claims no shadows).
name: env_diffuse_sphere_studio
objects:
  - name: ball
    geometry: {type: sphere, radius: 0.8, subdivisions: 5}
    material: {type: lambert, kd: [0.7, 0.6, 0.5]}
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
