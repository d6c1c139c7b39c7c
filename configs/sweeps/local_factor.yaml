# Group "factor" (survey §6.2.3): separable_svd [36] and homomorphic_factorization [51] along their knobs,
# on a glossy isotropic probe (Cook-Torrance + Blinn-Phong spheres) and an anisotropic one (Ward torus),
# plus the starter teapot scene (Blinn-Phong teapot on a Lambertian ground). The techniques cast no
# shadows: the probes have shadows off; the teapot scene keeps its shadows, so there the error includes
# the missing shadow of the teapot on the ground.
# Run: .venv/bin/shadelab run configs/sweeps/local_factor.yaml --out runs/local_factor
name: local_factor
resolution: [96, 72]
reference: {spp: 128, seed: 0, replicas: 8}
scenes:
  factor_glossy_spheres: ../scenes/factor_glossy_spheres.yaml
  factor_anisotropic: ../scenes/factor_anisotropic.yaml
  teapot_point: ../scenes/teapot_point.yaml
techniques:
  - {type: separable_svd, reparameterization: half_difference, resolution: 16, terms: {sweep: [1, 2, 4, 8]}}
  - {type: separable_svd, reparameterization: standard, resolution: 16, terms: {sweep: [1, 2, 4, 8]}}
  - {type: separable_svd, reparameterization: half_difference, terms: 4, resolution: {sweep: [8, 16, 32]}}
  - {type: homomorphic_factorization, resolution: {sweep: [4, 8, 16, 32]}}
  - {type: phong_per_pixel}
metrics: [rmse, relmse, bias, psnr, ssim]
output: {dir: runs/local_factor, images: true}
timing: {repeats: 5, warmup: 1, threads: 1}
