# The bump group's techniques along their knobs (issue 5, section L):
# - bump_blinn_phong (§6.3.1 [41]) along the normal map's resolution, with Kilgard's defaults (RGB8
#   texels, self-shadowing clamp) and with float texels and the hemisphere rule's step alone (the
#   approximation then is the resolution only), on the bump-mapped plane;
# - mcallister_sbrdf (§6.3.2 [50]) along its Lafortune lobes, on the checkered anisotropic Ward sphere
#   and on the bumped Blinn-Phong plane (lobes fitted to Blinn-Phong, shading on the bumped normal).
# bump_blinn_phong skips the Ward sphere (it needs blinn_phong materials).
# Run: .venv/bin/shadelab run configs/sweeps/local_bump.yaml --out runs/local_bump
name: local_bump
resolution: [96, 72]
reference: {spp: 128, seed: 0, replicas: 8}
scenes:
  bump_plane: ../scenes/bump_plane.yaml
  sbrdf_sphere: ../scenes/sbrdf_sphere.yaml
techniques:
  - {type: bump_blinn_phong, resolution: {sweep: [8, 16, 32, 64, 128]}}
  - {type: bump_blinn_phong, encoding: float, self_shadow: step, resolution: {sweep: [8, 16, 32, 64, 128]}}
  - {type: mcallister_sbrdf, lobes: {sweep: [1, 2, 3]}}
metrics: [rmse, relmse, bias, psnr, ssim, flip]
output: {dir: runs/local_bump, images: true}
timing: {repeats: 5, warmup: 1, threads: 1}
