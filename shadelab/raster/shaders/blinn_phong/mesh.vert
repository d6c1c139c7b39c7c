#version 330 core
// Forward Blinn-Phong pass (shadelab bench kernels): world-space position and normal per fragment.
layout(location = 0) in vec3 position;
layout(location = NORMAL_LOC) in vec3 normal;
layout(location = INST_M_LOC) in mat4 inst_m;

uniform mat4 M;
uniform mat4 V;
uniform mat4 P;

out vec3 frag_position;
out vec3 frag_normal;

void main()
{
    mat4 model = M * inst_m;
    vec4 world = model * vec4(position, 1.0);
    frag_position = world.xyz;
    frag_normal = normalize(mat3(transpose(inverse(model))) * normal);
    gl_Position = P * V * world;
}
