# The CI metric table (.ci/run): as few small scenes as cover every registered technique's needs,
# each technique at two knob settings where it has a knob. Rows are checked against
# configs/ci_baseline.csv (relMSE <= 1.1 x baseline + 3 x ref_noise).
name: ci
resolution: [64, 48]
reference: {spp: 64, seed: 0, replicas: 8}
scenes:
  teapot_point: scenes/teapot_point.yaml
  vase_file: scenes/vase_file.yaml
  spheres_occlusion: scenes/spheres_occlusion.yaml
techniques:
  - {type: phong_per_pixel}
metrics: [rmse, relmse, bias, psnr, ssim]
output: {dir: runs/ci, images: true}
timing: {repeats: 5, warmup: 1, threads: 1}
