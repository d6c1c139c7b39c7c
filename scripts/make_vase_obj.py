"""Writes configs/meshes/vase.obj: a surface of revolution with its own normals and UVs.

The lab's file-loading path (trimesh, the file's vn/vt kept) needs a mesh file that is not one of the
procedural shapes; this one is generated so that it is reproducible. Run from the repository root:
    .venv/bin/python scripts/make_vase_obj.py
"""

import math
from pathlib import Path

import torch

from shadelab.geometry.shapes import parametric_mesh


def profile(uv: torch.Tensor) -> torch.Tensor:
    a = 2.0 * math.pi * uv[:, 0]
    y = uv[:, 1]
    r = 0.35 + 0.25 * torch.sin(math.pi * (1.2 * y + 0.1)) + 0.08 * torch.cos(5.0 * math.pi * y)
    # u runs clockwise seen from +Y so that dP/du x dP/dv points outward.
    return torch.stack([r * torch.cos(a), 1.6 * y - 0.8, -r * torch.sin(a)], -1)


def main() -> None:
    m = parametric_mesh(profile, 32, 16)
    out = Path("configs/meshes/vase.obj")
    lines = ["# shadelab vase: surface of revolution (scripts/make_vase_obj.py), with normals and UVs"]
    lines += [f"v {x:.7f} {y:.7f} {z:.7f}" for x, y, z in m.vertices.tolist()]
    lines += [f"vt {u:.7f} {v:.7f}" for u, v in m.uvs.tolist()]
    lines += [f"vn {x:.7f} {y:.7f} {z:.7f}" for x, y, z in m.normals.tolist()]
    lines += ["f " + " ".join(f"{i + 1}/{i + 1}/{i + 1}" for i in f) for f in m.faces.tolist()]
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}: {m.num_vertices} vertices, {m.num_faces} faces")


if __name__ == "__main__":
    main()
