"""Geometry: meshes, procedural shapes, cameras, rays (Embree), sampling and frames."""
