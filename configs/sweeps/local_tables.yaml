# Group "tables" (survey §6.2.2 [27, 29], §6.3.2 [37]): each technique along its knob on its probe scene.
# Run: .venv/bin/shadelab run configs/sweeps/local_tables.yaml --out runs/local_tables
# Techniques that cannot serve a scene are skipped with their reason (each probe suits one technique).
name: local_tables
resolution: [96, 72]
reference: {spp: 128, seed: 0, replicas: 8}
scenes:
  tables_ct_spheres: ../scenes/tables_ct_spheres.yaml
  tables_banks_torus: ../scenes/tables_banks_torus.yaml
  tables_sv_textured: ../scenes/tables_sv_textured.yaml
sweep:
  scenes.tables_ct_spheres.objects.0.material.roughness: [0.05, 0.2]
techniques:
  - {type: heidrich_seidel_ct, resolution: {sweep: [8, 16, 32, 64, 128, 256]}, precision: {sweep: [8bit, fp16, fp32]}}
  - {type: heidrich_seidel_ct, resolution: {sweep: [16, 64, 256]}, d_param: cos}
  - {type: heidrich_seidel_banks, resolution: {sweep: [8, 16, 32, 64, 128, 256]}}
  - {type: kautz_seidel_sv, resolution: {sweep: [8, 16, 32, 64, 128, 256, 512]}, precision: {sweep: [8bit, fp32]}}
metrics: [rmse, relmse, bias, psnr, ssim]
output: {dir: runs/local_tables, images: true}
timing: {repeats: 5, warmup: 1, threads: 1}
