# Group "envphong" (survey §7.3.3 and §7.3.7): env_phong [29, 54] along its map resolution (plain
# variant on Phong materials, the Fresnel variant of Eq. 23 on phong_fresnel ones, and the four
# parameterisations on the sky probe), and mcallister_lafortune_env [50] along its exponent levels on
# an anisotropic, a mixed-exponent and a shift-variant (textured exponent) Lafortune probe (and
# along its map resolution on the anisotropic one). The probes have shadows off
# (neither technique self-shadows); envphong_shadowed keeps its shadows: there the error includes the
# sphere's missing shadow on the ground.
# Run: .venv/bin/shadelab run configs/sweeps/envmap_envphong.yaml --out runs/envmap_envphong
name: envmap_envphong
resolution: [96, 72]
reference: {spp: 128, seed: 0, replicas: 8}
scenes:
  envphong_sphere_sky: ../scenes/envphong_sphere_sky.yaml
  envphong_fresnel_studio: ../scenes/envphong_fresnel_studio.yaml
  envphong_shadowed: ../scenes/envphong_shadowed.yaml
  envphong_lafortune_aniso: ../scenes/envphong_lafortune_aniso.yaml
  envphong_lafortune_textured: ../scenes/envphong_lafortune_textured.yaml
  envphong_lafortune_mixed: ../scenes/envphong_lafortune_mixed.yaml
techniques:
  - {type: env_phong, resolution: {sweep: [8, 16, 32, 64]}, scenes: [envphong_sphere_sky, envphong_shadowed]}
  - {type: env_phong, parameterization: cube, resolution: {sweep: [8, 16, 32]}, scenes: [envphong_sphere_sky]}
  - {type: env_phong, parameterization: latlong, resolution: {sweep: [8, 16, 32]}, scenes: [envphong_sphere_sky]}
  - {type: env_phong, parameterization: sphere, resolution: {sweep: [8, 16, 32]}, scenes: [envphong_sphere_sky]}
  - {type: env_phong, variant: fresnel, resolution: {sweep: [8, 16, 32, 64]}, scenes: [envphong_fresnel_studio]}
  - {type: mcallister_lafortune_env, levels: {sweep: [1, 2, 3, 5, 9]}, scenes: [envphong_lafortune_mixed]}
  - {type: mcallister_lafortune_env, levels: {sweep: [1, 2]}, scenes: [envphong_lafortune_aniso, envphong_lafortune_textured]}
  - {type: mcallister_lafortune_env, levels: 2, resolution: {sweep: [8, 16, 32]}, scenes: [envphong_lafortune_aniso]}
metrics: [rmse, relmse, bias, psnr, ssim]
output: {dir: runs/envmap_envphong, images: true}
timing: {repeats: 5, warmup: 1, threads: 1}
