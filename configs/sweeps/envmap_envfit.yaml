# Group "envfit" (survey §7.3.4 [35], §7.3.6 [39]): kautz_mccool_iso and banks_env along their knobs on
# the scenes that suit them (each technique skips the others' scenes with its reason).
# Run: .venv/bin/shadelab run configs/sweeps/envmap_envfit.yaml --out runs/envmap_envfit
name: envmap_envfit
resolution: [96, 72]
reference: {spp: 128, seed: 0, replicas: 8}
scenes:
  envfit_spheres_sky: ../scenes/envfit_spheres_sky.yaml
  envfit_copper_teapot_studio: ../scenes/envfit_copper_teapot_studio.yaml
  envfit_copper_teapot_studio_shadowed: ../scenes/envfit_copper_teapot_studio_shadowed.yaml
  envfit_banks_torus_studio: ../scenes/envfit_banks_torus_studio.yaml
  envfit_banks_torus_studio_shadowed: ../scenes/envfit_banks_torus_studio_shadowed.yaml
techniques:
  - {type: kautz_mccool_iso, variant: 3d, resolution: {sweep: [8, 16, 32]},
     scenes: [envfit_spheres_sky, envfit_copper_teapot_studio, envfit_copper_teapot_studio_shadowed]}
  - {type: kautz_mccool_iso, variant: 3d, resolution: 64, scenes: [envfit_spheres_sky]}
  - {type: kautz_mccool_iso, variant: 2d, resolution: {sweep: [8, 16, 32, 64]},
     scenes: [envfit_spheres_sky, envfit_copper_teapot_studio, envfit_copper_teapot_studio_shadowed]}
  - {type: kautz_mccool_iso, variant: 2d, resolution: 32, lobes: {sweep: [2, 3]},
     scenes: [envfit_spheres_sky, envfit_copper_teapot_studio]}
  - {type: kautz_mccool_iso, variant: 3d, resolution: 32, target: brdf_cos,
     scenes: [envfit_spheres_sky, envfit_copper_teapot_studio]}
  - {type: banks_env, resolution: {sweep: [4, 8, 16, 32]},
     scenes: [envfit_banks_torus_studio, envfit_banks_torus_studio_shadowed]}
metrics: [rmse, relmse, bias, flip, ssim]
output: {dir: runs/envmap_envfit, images: true}
timing: {repeats: 5, warmup: 1, threads: 1}
