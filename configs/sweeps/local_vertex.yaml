# Group "vertex" (survey §6.1, §6.2.1 [62, 56], §6.4.3 [15]): the per-vertex techniques along their
# curves. opengl_gouraud and vertex_analytic have no knob: their curve is the mesh's tessellation, swept
# here in the scenes (zipped: level i of every scene together); vertex_interreflection sweeps
# `directions` on the diffuse corner (scored against the reference with shadows and one bounce).
# phong_per_pixel is the exact per-pixel baseline on the Blinn-Phong teapot.
# Run: .venv/bin/shadelab run configs/sweeps/local_vertex.yaml --out runs/local_vertex
# Techniques that cannot serve a scene are skipped with their reason.
name: local_vertex
resolution: [96, 72]
reference: {spp: 128, seed: 0, replicas: 8}
scenes:
  gouraud_teapot: ../scenes/gouraud_teapot.yaml
  minnaert_torus: ../scenes/minnaert_torus.yaml
  diffuse_corner: ../scenes/diffuse_corner.yaml
zip:
  scenes.gouraud_teapot.objects.0.geometry.subdivisions: [0, 1, 2, 3, 4]
  scenes.minnaert_torus.objects.0.geometry.subdivisions: [1, 2, 3, 4, 5]
  scenes.minnaert_torus.objects.1.geometry.subdivisions: [1, 2, 3, 4, 5]
  scenes.diffuse_corner.objects.0.geometry.subdivisions: [1, 2, 3, 4, 5]
  scenes.diffuse_corner.objects.1.geometry.subdivisions: [1, 2, 3, 4, 5]
techniques:
  - {type: phong_per_pixel}
  - {type: opengl_gouraud}
  - {type: vertex_analytic}
  - {type: vertex_interreflection, directions: {sweep: [4, 16, 64, 256]}}
metrics: [rmse, relmse, bias, psnr, ssim]
output: {dir: runs/local_vertex, images: true}
timing: {repeats: 5, warmup: 1, threads: 1}
