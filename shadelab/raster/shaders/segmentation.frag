#version 330 core
// Visibility pass: writes (first primitive id of this mesh + gl_PrimitiveID + 1) as 24 bits in RGB.
// pyrender passes the per-node `color` divided by 255; shadelab puts the mesh's primitive offset in it
// as three bytes, so the id survives the 8-bit colour buffer exactly. 0 is the background.
uniform vec3 color;
out vec4 frag_color;

void main()
{
    int base = int(round(color.r * 255.0)) + 256 * int(round(color.g * 255.0))
             + 65536 * int(round(color.b * 255.0));
    int id = base + gl_PrimitiveID + 1;
    frag_color = vec4(float(id & 255), float((id >> 8) & 255), float((id >> 16) & 255), 255.0) / 255.0;
}
