# The CI metric table (.ci/run): as few small scenes as cover every registered technique's needs,
# each technique at two knob settings where it has a knob. Rows are checked against
# configs/ci_baseline.csv (relMSE <= 1.1 x baseline + 3 x ref_noise). Entries name the scenes they
# run on, so the table holds the pairings that mean something (the starter scenes keep every
# technique that has no `scenes:`).
name: ci
resolution: [64, 48]
reference: {spp: 64, seed: 0, replicas: 8}
scenes:
  teapot_point: scenes/teapot_point.yaml
  vase_file: scenes/vase_file.yaml
  spheres_occlusion: scenes/spheres_occlusion.yaml
  minnaert_torus: scenes/minnaert_torus.yaml
  diffuse_corner: scenes/diffuse_corner.yaml
  tables_ct_spheres: scenes/tables_ct_spheres.yaml
  tables_banks_torus: scenes/tables_banks_torus.yaml
  tables_sv_textured: scenes/tables_sv_textured.yaml
  factor_glossy_spheres: scenes/factor_glossy_spheres.yaml
  factor_anisotropic: scenes/factor_anisotropic.yaml
  bump_plane: scenes/bump_plane.yaml
  sbrdf_sphere: scenes/sbrdf_sphere.yaml
  heightfield_grazing: scenes/heightfield_grazing.yaml
  heightfield_bounce: scenes/heightfield_bounce.yaml
techniques:
  - {type: phong_per_pixel, scenes: [teapot_point, vase_file, spheres_occlusion]}
  - {type: opengl_gouraud, scenes: [teapot_point]}
  - {type: vertex_analytic, scenes: [minnaert_torus]}
  - {type: vertex_interreflection, directions: {sweep: [8, 64]}, scenes: [diffuse_corner]}
  - {type: heidrich_seidel_ct, resolution: {sweep: [16, 128]}, scenes: [tables_ct_spheres]}
  - {type: heidrich_seidel_banks, resolution: {sweep: [16, 128]}, scenes: [tables_banks_torus]}
  - {type: kautz_seidel_sv, resolution: {sweep: [16, 256]}, scenes: [tables_sv_textured]}
  - {type: separable_svd, resolution: 16, terms: {sweep: [1, 4]}, scenes: [factor_glossy_spheres, factor_anisotropic]}
  - {type: separable_svd, resolution: 16, terms: 4, reparameterization: standard, scenes: [factor_glossy_spheres]}
  - {type: homomorphic_factorization, resolution: {sweep: [8, 16]}, scenes: [factor_glossy_spheres, factor_anisotropic]}
  - {type: bump_blinn_phong, resolution: {sweep: [16, 128]}, scenes: [bump_plane]}
  - {type: mcallister_sbrdf, lobes: {sweep: [1, 2]}, scenes: [sbrdf_sphere]}
  - {type: shadow_volume, scenes: [teapot_point, spheres_occlusion]}
  - {type: shadow_map, resolution: 256, filter: nearest, bias: 0.05, scenes: [teapot_point, spheres_occlusion]}
  - {type: shadow_map, resolution: 1024, filter: pcf2, bias: 0.05, scenes: [teapot_point, spheres_occlusion]}
  - {type: horizon_map, azimuths: {sweep: [8, 32]}, scenes: [heightfield_grazing]}
  - {type: horizon_ellipse, resolution: {sweep: [16, 64]}, scenes: [heightfield_grazing]}
  - {type: heightfield_interreflection, directions: {sweep: [16, 64]}, scenes: [heightfield_bounce]}
metrics: [rmse, relmse, bias, psnr, ssim]
output: {dir: runs/ci, images: true}
timing: {repeats: 5, warmup: 1, threads: 1}
