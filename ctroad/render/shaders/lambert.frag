#version 330 core
// ctroad's live shading: the base colour lit by the ambient light and the directional
// lights, Lambert's cosine law only (no specular term, no shadow maps, no image-based
// light). On a software rasteriser the physically based program costs about three
// times as much per pixel, and per pixel is where a 640x480 frame's time goes.
// Same uniforms as pyrender's mesh program; the output is gamma-encoded as its is.

struct DirectionalLight {
    vec3 color;
    float intensity;
    vec3 direction;
};

struct Material {
    vec4 base_color_factor;
#ifdef HAS_BASE_COLOR_TEX
    sampler2D base_color_texture;
#endif
};

uniform Material material;
uniform DirectionalLight directional_lights[MAX_DIRECTIONAL_LIGHTS];
uniform int n_directional_lights;
uniform vec3 ambient_light;

#ifdef NORMAL_LOC
in vec3 frag_normal;
#endif
#ifdef TEXCOORD_0_LOC
in vec2 uv_0;
#endif
#ifdef COLOR_0_LOC
in vec4 color_multiplier;
#endif

out vec4 frag_color;

const float PI = 3.141592653589793;
const float DIELECTRIC = 0.04;   // the share a dielectric reflects specularly

void main()
{
    vec4 base = material.base_color_factor;
#if defined(HAS_BASE_COLOR_TEX) && defined(TEXCOORD_0_LOC)
    vec4 texel = texture(material.base_color_texture, uv_0);
    base *= vec4(pow(texel.rgb, vec3(2.2)), texel.a);
#endif
#ifdef COLOR_0_LOC
    base *= color_multiplier;
#endif
    vec3 light = ambient_light;
#ifdef NORMAL_LOC
    vec3 n = normalize(frag_normal);
    for (int i = 0; i < n_directional_lights; i++) {
        float nl = max(dot(n, -directional_lights[i].direction), 0.0);
        light += directional_lights[i].color * directional_lights[i].intensity * nl * (1.0 - DIELECTRIC) / PI;
    }
#else
    light += vec3(1.0);
#endif
    frag_color = clamp(vec4(pow(base.rgb * light, vec3(1.0 / 2.2)), base.a), 0.0, 1.0);
}
