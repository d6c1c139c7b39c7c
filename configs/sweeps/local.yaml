# Section L of the catalogue (issue 5): every local-illumination technique along its knob, on the scenes
# that suit it, with the time-against-error plots (pareto_*.png). One file per family holds the same
# rows in more detail: local_vertex, local_tables, local_factor, local_bump, local_horizon, local_shadow.
#   - local_teapot / local_bumpy_sphere: point lights, no shadows, the material swept through Blinn-Phong,
#     Cook-Torrance, Ward (anisotropic), Banks and Lafortune: the BRDF rows (tables, factorisations,
#     per-vertex, per-pixel) meet on the same geometry; each skips the materials it cannot serve;
#   - gouraud_teapot, minnaert_torus, diffuse_corner: the per-vertex rows along the mesh's subdivision;
#   - the tables_*, factor_*, bump_plane and sbrdf_sphere probes of each family;
#   - heightfield_grazing / heightfield_bounce: the bump self-shadowing and interreflection rows on real
#     height fields, where the shadowed (one-bounce) reference is exact;
#   - shadow_probe_point / shadow_probe_sun: a ground plane with objects for the shadow rows.
# Run: .venv/bin/shadelab run configs/sweeps/local.yaml --out runs/local
name: local
resolution: [96, 72]
reference: {spp: 128, seed: 0, replicas: 8}
scenes:
  local_teapot: ../scenes/local_teapot.yaml
  local_bumpy_sphere: ../scenes/local_bumpy_sphere.yaml
  gouraud_teapot: ../scenes/gouraud_teapot.yaml
  minnaert_torus: ../scenes/minnaert_torus.yaml
  diffuse_corner: ../scenes/diffuse_corner.yaml
  tables_ct_spheres: ../scenes/tables_ct_spheres.yaml
  tables_banks_torus: ../scenes/tables_banks_torus.yaml
  tables_sv_textured: ../scenes/tables_sv_textured.yaml
  factor_glossy_spheres: ../scenes/factor_glossy_spheres.yaml
  factor_anisotropic: ../scenes/factor_anisotropic.yaml
  bump_plane: ../scenes/bump_plane.yaml
  sbrdf_sphere: ../scenes/sbrdf_sphere.yaml
  heightfield_grazing: ../scenes/heightfield_grazing.yaml
  heightfield_bounce: ../scenes/heightfield_bounce.yaml
  shadow_probe_point: ../scenes/shadow_probe_point.yaml
  shadow_probe_sun: ../scenes/shadow_probe_sun.yaml
sweep:
  scenes.local_teapot.objects.0.material: &materials
    - {type: blinn_phong, kd: [0.3, 0.18, 0.1], ks: [0.5, 0.5, 0.5], exponent: 60}
    - {type: cook_torrance, kd: [0.05, 0.05, 0.05], ks: [1, 1, 1], roughness: 0.2, f0: [0.95, 0.64, 0.54]}
    - {type: ward, kd: [0.15, 0.15, 0.2], ks: [0.4, 0.4, 0.4], alpha_x: 0.1, alpha_y: 0.35}
    - {type: banks, kd: [0.25, 0.15, 0.08], ks: [0.6, 0.6, 0.6], exponent: 40}
    - {type: lafortune, kd: [0.1, 0.1, 0.1], lobes: [{rho: [0.6, 0.5, 0.4], c: [-1.0, -1.0, 0.95], n: 25}]}
  scenes.local_bumpy_sphere.objects.0.material: *materials
zip:
  scenes.gouraud_teapot.objects.0.geometry.subdivisions: [0, 1, 2, 3, 4]
  scenes.minnaert_torus.objects.0.geometry.subdivisions: [1, 2, 3, 4, 5]
  scenes.minnaert_torus.objects.1.geometry.subdivisions: [1, 2, 3, 4, 5]
  scenes.diffuse_corner.objects.0.geometry.subdivisions: [1, 2, 3, 4, 5]
  scenes.diffuse_corner.objects.1.geometry.subdivisions: [1, 2, 3, 4, 5]
techniques:
  # §6.1-6.2.1: per pixel and per vertex
  - {type: phong_per_pixel, scenes: [local_teapot, local_bumpy_sphere, gouraud_teapot]}
  - {type: opengl_gouraud, scenes: [local_teapot, local_bumpy_sphere, gouraud_teapot]}
  - {type: vertex_analytic, scenes: [local_teapot, local_bumpy_sphere, minnaert_torus]}
  # §6.2.2: analytic decompositions into tables
  - {type: heidrich_seidel_ct, resolution: {sweep: [8, 16, 32, 64, 128, 256]}, precision: {sweep: [8bit, fp16, fp32]},
     scenes: [local_teapot, local_bumpy_sphere, tables_ct_spheres]}
  - {type: heidrich_seidel_banks, resolution: {sweep: [8, 16, 32, 64, 128, 256]},
     scenes: [local_teapot, local_bumpy_sphere, tables_banks_torus]}
  # §6.2.3: numerical decompositions of the scene's own BRDF
  - {type: separable_svd, reparameterization: {sweep: [standard, half_difference]}, resolution: 16, terms: {sweep: [1, 2, 4, 8]},
     scenes: [local_teapot, local_bumpy_sphere, factor_glossy_spheres, factor_anisotropic]}
  - {type: homomorphic_factorization, resolution: {sweep: [4, 8, 16, 32]},
     scenes: [local_teapot, local_bumpy_sphere, factor_glossy_spheres, factor_anisotropic]}
  # §6.3: inhomogeneous BRDFs and bump mapping
  - {type: bump_blinn_phong, resolution: {sweep: [8, 16, 32, 64, 128]}, scenes: [bump_plane]}
  - {type: kautz_seidel_sv, resolution: {sweep: [8, 16, 32, 64, 128, 256]}, precision: {sweep: [8bit, fp32]},
     scenes: [local_teapot, local_bumpy_sphere, tables_sv_textured]}
  - {type: mcallister_sbrdf, lobes: {sweep: [1, 2, 3]}, scenes: [local_teapot, local_bumpy_sphere, sbrdf_sphere, bump_plane]}
  # §6.4: shadows and interreflections
  - {type: shadow_volume, scenes: [shadow_probe_point, shadow_probe_sun]}
  - {type: shadow_map, resolution: {sweep: [64, 128, 256, 512, 1024, 2048]}, filter: {sweep: [nearest, pcf2]}, bias: 0.05,
     scenes: [shadow_probe_point, shadow_probe_sun]}
  - {type: shadow_map, resolution: 512, filter: pcf2, bias: {sweep: [0.0, 0.001, 0.01, 0.03, 0.1, 0.3, 1.0]},
     scenes: [shadow_probe_point]}
  - {type: horizon_map, azimuths: {sweep: [4, 8, 16, 32]}, scenes: [heightfield_grazing, heightfield_bounce]}
  - {type: horizon_ellipse, resolution: {sweep: [16, 32, 64, 128]}, scenes: [heightfield_grazing, heightfield_bounce]}
  - {type: heightfield_interreflection, directions: {sweep: [8, 16, 32, 64, 128]}, scenes: [heightfield_bounce]}
  - {type: vertex_interreflection, directions: {sweep: [4, 16, 64, 256]}, scenes: [diffuse_corner]}
metrics: [rmse, relmse, bias, psnr, ssim, flip]
output: {dir: runs/local, images: true}
timing: {repeats: 5, warmup: 1, threads: 1}
