# The main job of `make run`: a small sweep over the starter scenes (per-pixel and per-vertex Blinn-Phong,
# exact shadow volumes against shadow maps along their resolution), with its table, images and plots.
name: quickstart
resolution: [192, 144]
reference: {spp: 128, seed: 0, replicas: 8}
scenes:
  teapot_point: scenes/teapot_point.yaml
  spheres_occlusion: scenes/spheres_occlusion.yaml
  vase_file: scenes/vase_file.yaml
sweep:
  scenes.teapot_point.objects.0.material.exponent: [20, 200]
techniques:
  - {type: phong_per_pixel}
  - {type: opengl_gouraud}
  - {type: shadow_volume}
  - {type: shadow_map, resolution: {sweep: [128, 512, 2048]}, filter: pcf2, bias: 0.05}
metrics: [rmse, relmse, bias, psnr, ssim, flip]
output: {dir: runs/quickstart, images: true}
