# The main job of `make run`: a small sweep over the lab's starter scenes.
name: quickstart
resolution: [256, 192]
scenes:
  teapot_point: scenes/teapot_point.yaml
  spheres_occlusion: scenes/spheres_occlusion.yaml
  vase_file: scenes/vase_file.yaml
