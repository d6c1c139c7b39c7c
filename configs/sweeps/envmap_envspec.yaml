# Section G, group "envspec" (issue 6): env_specular (§7.3.1, Eq. 15) and env_diffuse (§7.3.2, Eq. 18)
# along their knobs on the probe scenes that suit them (each technique is restricted to its scenes):
#   - env_mirror_*: mirror sphere and teapot under sun-and-sky and in the studio (unshadowed), and the
#     shadowed teapot, where env_specular misses the teapot's reflection of itself;
#   - env_diffuse_*: a Lambert sphere in the studio, a torus under sun-and-sky (and its shadowed twin,
#     the self-occlusion env_diffuse misses), a bumpy sphere under a band-limited SH field.
# env_specular sweeps `resolution` once per parameterisation (latlong [R, 2R], cube 6 x R^2, sphere
# R^2, paraboloid 2 x R^2; scripts/repro_env_parameterizations.py compares them at equal texel counts).
# Run: .venv/bin/shadelab run configs/sweeps/envmap_envspec.yaml --out runs/envmap_envspec
name: envmap_envspec
resolution: [96, 72]
reference: {spp: 128, seed: 0, replicas: 8}
scenes:
  env_mirror_sphere_sky: ../scenes/env_mirror_sphere_sky.yaml
  env_mirror_teapot_studio: ../scenes/env_mirror_teapot_studio.yaml
  env_mirror_teapot_sky_shadowed: ../scenes/env_mirror_teapot_sky_shadowed.yaml
  env_diffuse_sphere_studio: ../scenes/env_diffuse_sphere_studio.yaml
  env_diffuse_torus_sky: ../scenes/env_diffuse_torus_sky.yaml
  env_diffuse_torus_sky_shadowed: ../scenes/env_diffuse_torus_sky_shadowed.yaml
  env_diffuse_bumpy_sh: ../scenes/env_diffuse_bumpy_sh.yaml
techniques:
  - {type: env_specular, parameterization: latlong, resolution: {sweep: [8, 16, 32, 64, 128]},
     scenes: [env_mirror_sphere_sky, env_mirror_teapot_studio, env_mirror_teapot_sky_shadowed]}
  - {type: env_specular, parameterization: cube, resolution: {sweep: [8, 16, 32, 64, 128]},
     scenes: [env_mirror_sphere_sky, env_mirror_teapot_studio, env_mirror_teapot_sky_shadowed]}
  - {type: env_specular, parameterization: sphere, resolution: {sweep: [16, 32, 64, 128, 256]},
     scenes: [env_mirror_sphere_sky, env_mirror_teapot_studio]}
  - {type: env_specular, parameterization: paraboloid, resolution: {sweep: [8, 16, 32, 64, 128]},
     scenes: [env_mirror_sphere_sky, env_mirror_teapot_studio]}
  - {type: env_diffuse, resolution: {sweep: [2, 4, 8, 16, 32]},
     scenes: [env_diffuse_sphere_studio, env_diffuse_torus_sky, env_diffuse_torus_sky_shadowed, env_diffuse_bumpy_sh]}
metrics: [rmse, relmse, bias, psnr, ssim, flip]
output: {dir: runs/envmap_envspec, images: true}
