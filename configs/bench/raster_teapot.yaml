# The raster benchmark's scene: the teapot alone, filling most of the frame.
name: raster_teapot
objects:
  - name: teapot
    geometry: {type: teapot, subdivisions: 4}
    material: {type: blinn_phong}
cameras:
  - {position: [0.4, 1.1, 2.6], look_at: [0, 0, 0], fov_deg: 40}
