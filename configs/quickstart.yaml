# The main job of `make run`: a small sweep over the starter scenes, with its table, images and plots.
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
metrics: [rmse, relmse, bias, psnr, ssim, flip]
output: {dir: runs/quickstart, images: true}
