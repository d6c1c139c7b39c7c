# Group "shadow" (survey §6.4.1): shadow_map along its knobs against shadow_volume (exact hard shadows)
# on the shadow probes (teapot, sphere and torus knot over a ground plane), point and directional light,
# scored against the shadowed reference (shadows: true, bounces: 0).
name: local_shadow
resolution: [96, 72]
reference: {spp: 128, seed: 0, replicas: 8}
scenes:
  shadow_probe_point: ../scenes/shadow_probe_point.yaml
  shadow_probe_sun: ../scenes/shadow_probe_sun.yaml
techniques:
  - {type: shadow_volume}
  - {type: shadow_map, resolution: {sweep: [64, 128, 256, 512, 1024, 2048]}, filter: nearest, bias: 0.05}
  - {type: shadow_map, resolution: {sweep: [64, 128, 256, 512, 1024, 2048]}, filter: pcf2, bias: 0.05}
  - {type: shadow_map, resolution: 512, filter: {sweep: [nearest, pcf2, pcf3, pcf5]}, bias: 0.05}
  - {type: shadow_map, resolution: 512, filter: pcf2, bias: {sweep: [0.0, 0.001, 0.01, 0.03, 0.1, 0.3, 1.0]}}
metrics: [rmse, relmse, bias, psnr, ssim, flip]
output: {dir: runs/local_shadow, images: true}
timing: {repeats: 5, warmup: 1, threads: 1}
