#version 330 core
// Per-pixel normalised Blinn-Phong (DESIGN.md's blinn_phong), the hemisphere rule, point and
// directional lights, tonemapped for display. Uniform names are pyrender's own; the material is a
// MetallicRoughnessMaterial carrying kd (base_color_factor), ks (emissive_factor) and the exponent / 1e4
// (roughness_factor); ambient_light.x carries the display exposure 1 / p99.
#define PI 3.14159265358979

struct DirectionalLight { vec3 direction; vec3 color; float intensity; };
struct PointLight { vec3 position; vec3 color; float intensity; };
struct Material { vec4 base_color_factor; float metallic_factor; float roughness_factor; vec3 emissive_factor; };

uniform DirectionalLight directional_lights[MAX_DIRECTIONAL_LIGHTS + 1];
uniform PointLight point_lights[MAX_POINT_LIGHTS + 1];
uniform int n_directional_lights;
uniform int n_point_lights;
uniform vec3 ambient_light;
uniform vec3 cam_pos;
uniform Material material;

in vec3 frag_position;
in vec3 frag_normal;
out vec4 frag_color;

vec3 brdf_cos(vec3 n, vec3 ng, vec3 v, vec3 l, vec3 kd, vec3 ks, float N)
{
    float nl = dot(n, l);
    if (nl <= 0.0 || dot(ng, l) <= 0.0) return vec3(0.0);
    vec3 h = normalize(l + v);
    float cN = (N + 2.0) * (N + 4.0) / (8.0 * PI * (exp2(-0.5 * N) + N));
    return (kd / PI + ks * cN * pow(max(dot(n, h), 0.0), N)) * nl;
}

void main()
{
    vec3 v = normalize(cam_pos - frag_position);
    vec3 ng = normalize(cross(dFdx(frag_position), dFdy(frag_position)));
    if (dot(ng, frag_normal) < 0.0) ng = -ng;
    vec3 n = normalize(frag_normal);
    if (dot(n, v) <= 0.0) n = ng;
    vec3 kd = material.base_color_factor.rgb;
    vec3 ks = material.emissive_factor;
    float N = material.roughness_factor * 1.0e4;
    vec3 radiance = vec3(0.0);
    for (int i = 0; i < n_point_lights; i++) {
        vec3 d = point_lights[i].position - frag_position;
        float r2 = dot(d, d);
        radiance += brdf_cos(n, ng, v, d * inversesqrt(r2), kd, ks, N)
                  * point_lights[i].color * point_lights[i].intensity / r2;
    }
    for (int i = 0; i < n_directional_lights; i++) {
        vec3 l = -normalize(directional_lights[i].direction);
        radiance += brdf_cos(n, ng, v, l, kd, ks, N) * directional_lights[i].color * directional_lights[i].intensity;
    }
    vec3 x = clamp(radiance * ambient_light.x, 0.0, 1.0);
    vec3 srgb = mix(12.92 * x, 1.055 * pow(x, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, x));
    frag_color = vec4(srgb, 1.0);
}
