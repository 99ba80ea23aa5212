"""Shading model shared by the ``gl`` and ``ray`` renderers.

Both renderers must produce the same picture of the same mesh (the ``ray`` backend is
the fallback when EGL is missing and the cross-check in tests), so the lighting
constants and the procedural surface patterns live here, once. The GLSL fragment code
is generated from these constants; :mod:`render_ray` ports the same formulas to numba
with the same integer hash, so both backends draw the same planks, tiles and noise.

Patterns are computed from the world position of the surface point, on the two axes
orthogonal to the dominant normal axis (floors use (x, y); walls (x or y, z)), which
keeps textures fixed to the world as the camera moves, with no UVs in the mesh.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from PIL import Image

from compassnav.sim.mesh import Material

# --- camera clipping ---------------------------------------------------------------
NEAR_M = 0.05  # closest visible surface; the agent radius (0.18 m) keeps walls farther
FAR_M = 50.0  # farther than any house diagonal the generator builds

# --- lighting: Lambert with one directional light plus ambient ------------------------
_LIGHT = (0.35, 0.55, 1.0)  # mostly from above, tilted so walls facing x and y differ
_LIGHT_NORM = math.sqrt(sum(c * c for c in _LIGHT))
LIGHT_DIR = tuple(c / _LIGHT_NORM for c in _LIGHT)  # unit vector towards the light
AMBIENT = 0.45  # fraction of albedo seen in full shadow (indoor rooms are never black)
DIFFUSE = 0.55  # AMBIENT + DIFFUSE = 1: a surface facing the light shows its albedo
BACKGROUND_RGB = (0, 0, 0)  # pixels with no hit (never inside a closed house)

GOLDEN = 0.6180339887  # row stagger fraction: fract(row * GOLDEN) never repeats

# --- procedural patterns ----------------------------------------------------------
# Every material is one parameter set of the same pattern (cells with seams and a
# per-cell tint, one octave of value noise, triangle-wave stripes or a weave): one formula, so the
# GLSL and numba versions stay short and identical, and a new material is a table row.
NO_CELLS_M = 1.0e3  # a cell larger than any house: no seams, one tint


@dataclass(frozen=True)
class Pattern:
    """Parameters of the procedural pattern (metres, or factors on the vertex colour)."""

    cell_x: float = NO_CELLS_M  # cell size along the surface's first axis
    cell_y: float = NO_CELLS_M  # cell size along the second axis
    stagger: float = 0.0  # 1: each row of cells is shifted (boards), 0: a grid (tiles)
    cell_tint: float = 0.0  # +- half of this: per-cell brightness variation
    seam_m: float = 0.0  # seam width between cells
    seam_factor: float = 1.0  # seam brightness relative to the cell ...
    seam_absolute: float = 0.0  # ... or, with 1, seams take SEAM_RGB (tile grout)
    noise_freq: float = 0.0  # cells per metre of the value noise
    noise_ampl: float = 0.0  # noise contrast
    stripe_freq: float = 0.0  # stripes per metre along the second axis
    stripe_wobble: float = 0.0  # m: stripes wander with the noise (wood grain)
    stripe_ampl: float = 0.0  # stripe contrast
    weave: float = 0.0  # 1: multiply the stripes by crossing ones (a fabric weave)
    albedo_scale: float = 1.0  # < 1 for dark materials (screens)
    specular: float = 0.0  # Blinn-Phong highlight strength (glossy screens)
    sheen: float = 0.0  # grazing-angle reflection (glossy screens look lit, not black)


SEAM_RGB = (0.78, 0.77, 0.74)  # light grey tile grout, an absolute colour
# highlight exponent 2**SPECULAR_SQUARINGS = 32, by repeated squaring: pow() is an
# exp2/log2 pair on llvmpipe, and shading cost is paid per fragment (sin() was replaced
# by triangle waves for the same reason: together they halved the shader's share)
SPECULAR_SQUARINGS = 5

PATTERNS: dict[int, Pattern] = {
    Material.PLAIN: Pattern(),
    # oak-like boards 0.14 x 1.2 m with dark 4 mm seams and grain
    Material.WOOD_FLOOR: Pattern(
        cell_x=1.2,
        cell_y=0.14,
        stagger=1.0,
        cell_tint=0.22,
        seam_m=0.004,
        seam_factor=0.55,
        noise_freq=1.0 / 0.35,
        noise_ampl=0.04,
        stripe_freq=1.0 / 0.07,
        stripe_wobble=0.03,
        stripe_ampl=0.06,
    ),
    # 30 cm tiles with 8 mm light grout
    Material.TILE: Pattern(
        cell_x=0.30, cell_y=0.30, cell_tint=0.10, seam_m=0.008, seam_absolute=1.0
    ),
    # fine pile noise at 1.2 cm
    Material.CARPET: Pattern(noise_freq=1.0 / 0.012, noise_ampl=0.30),
    # subtle 5 cm mottling: walls stay flat-looking
    Material.PLASTER: Pattern(noise_freq=1.0 / 0.05, noise_ampl=0.05),
    # 6 mm weave plus 5 cm mottling
    Material.FABRIC: Pattern(
        noise_freq=1.0 / 0.05,
        noise_ampl=0.10,
        stripe_freq=1.0 / 0.006,
        stripe_ampl=0.12,
        weave=1.0,
    ),
    # dark glass: little albedo, a highlight and a grazing sheen
    Material.SCREEN: Pattern(albedo_scale=0.15, specular=0.55, sheen=0.10),
    # catalog models: no pattern; the gl renderer samples their texture instead of the
    # vertex colour (:func:`textured_fragment_shader`), the ray renderer keeps the colour
    Material.TEXTURED: Pattern(),
}
PATTERN_FIELDS = tuple(f.name for f in fields(Pattern))
NUM_MATERIALS = max(PATTERNS) + 1  # ids outside [0, NUM_MATERIALS) shade as PLAIN


def pattern_table() -> np.ndarray:
    """(NUM_MATERIALS, len(PATTERN_FIELDS)) float64 table, the numba side of PATTERNS."""
    table = np.zeros((NUM_MATERIALS, len(PATTERN_FIELDS)))
    for mid in range(NUM_MATERIALS):
        p = PATTERNS.get(mid, Pattern())
        table[mid] = [getattr(p, name) for name in PATTERN_FIELDS]
    return table


# integer hash constants (lowbias32 by C. Wellons), shared bit for bit by both backends
HASH_MUL_X = 0x8DA6B343
HASH_MUL_Y = 0xD8163841
HASH_MUL_1 = 0x7FEB352D
HASH_MUL_2 = 0x846CA68B
HASH_TO_UNIT = 1.0 / 4294967296.0  # uint32 -> [0, 1)


def _f(v: float) -> str:
    """A float literal GLSL accepts (always with a decimal point)."""
    return repr(float(v))


def _vec3(v: tuple[float, float, float]) -> str:
    return f"vec3({_f(v[0])}, {_f(v[1])}, {_f(v[2])})"


def _pattern_arrays() -> str:
    """GLSL const arrays, one per Pattern field, indexed by material id."""
    table = pattern_table()
    lines = []
    for k, name in enumerate(PATTERN_FIELDS):
        values = ", ".join(_f(v) for v in table[:, k])
        lines.append(f"const float P_{name}[{NUM_MATERIALS}] = float[{NUM_MATERIALS}]({values});")
    return "\n".join(lines)


_VERTEX_OUT = """uniform mat4 u_mvp;
in vec3 in_position;
in vec3 in_normal;
in vec3 in_color;
in ivec2 in_ids;  // (instance id, material id)
out vec3 v_world;
out vec3 v_normal;
out vec3 v_color;
flat out int v_instance;"""
_VERTEX_MAIN = """    v_world = in_position;
    v_normal = in_normal;
    v_color = in_color;
    v_instance = in_ids.x;
    // the projection flips y, so framebuffer row 0 is the top image row on readback
    gl_Position = u_mvp * vec4(in_position, 1.0);"""

VERTEX_SHADER = f"""
#version 330
{_VERTEX_OUT}
// the material's Pattern, looked up once per vertex and passed on flat
flat out vec4 v_cells;  // cell_x, cell_y, stagger, cell_tint
flat out vec4 v_seam;  // seam_m, seam_factor, seam_absolute, albedo_scale
flat out vec4 v_texture;  // noise_freq, noise_ampl, stripe_freq, stripe_ampl
flat out vec4 v_gloss;  // stripe_wobble, weave, specular, sheen
{_pattern_arrays()}
void main() {{
    int m = (in_ids.y >= 0 && in_ids.y < {NUM_MATERIALS}) ? in_ids.y : {Material.PLAIN};
    v_cells = vec4(P_cell_x[m], P_cell_y[m], P_stagger[m], P_cell_tint[m]);
    v_seam = vec4(P_seam_m[m], P_seam_factor[m], P_seam_absolute[m], P_albedo_scale[m]);
    v_texture = vec4(P_noise_freq[m], P_noise_ampl[m], P_stripe_freq[m], P_stripe_ampl[m]);
    v_gloss = vec4(P_stripe_wobble[m], P_weave[m], P_specular[m], P_sheen[m]);
{_VERTEX_MAIN}
}}
"""
"""The generic vertex shader: any material, its Pattern passed on to the fragment shader."""

MATERIAL_VERTEX_SHADER = f"""
#version 330
{_VERTEX_OUT}
void main() {{
{_VERTEX_MAIN}
}}
"""
"""The vertex shader of :func:`material_fragment_shader` programs (the pattern is constant there)."""

def _pattern_constants(material: int) -> str:
    """GLSL ``const vec4`` declarations of one material's Pattern, under the names the generic
    shader receives them by (flat inputs), so both programs share one fragment body."""
    p = dict(zip(PATTERN_FIELDS, pattern_table()[material], strict=True))

    def vec4(*names: str) -> str:
        return "vec4(" + ", ".join(_f(p[n]) for n in names) + ")"

    return "\n".join([
        f"const vec4 v_cells = {vec4('cell_x', 'cell_y', 'stagger', 'cell_tint')};",
        f"const vec4 v_seam = {vec4('seam_m', 'seam_factor', 'seam_absolute', 'albedo_scale')};",
        f"const vec4 v_texture = {vec4('noise_freq', 'noise_ampl', 'stripe_freq', 'stripe_ampl')};",
        f"const vec4 v_gloss = {vec4('stripe_wobble', 'weave', 'specular', 'sheen')};",
    ])


_FRAGMENT_TEMPLATE = f"""
#version 330
uniform vec3 u_eye;
uniform vec3 u_forward;
in vec3 v_world;
in vec3 v_normal;
in vec3 v_color;
flat in int v_instance;
{{pattern}}
layout(location = 0) out vec4 f_color;
layout(location = 1) out float f_depth;
layout(location = 2) out int f_instance;

float hash2(int ix, int iy) {{
    uint h = uint(ix) * {HASH_MUL_X}u ^ uint(iy) * {HASH_MUL_Y}u;
    h ^= h >> 16; h *= {HASH_MUL_1}u; h ^= h >> 15; h *= {HASH_MUL_2}u; h ^= h >> 16;
    return float(h) * {_f(HASH_TO_UNIT)};
}}

float vnoise(vec2 p) {{
    vec2 c = floor(p);
    vec2 f = p - c;
    vec2 w = f * f * (3.0 - 2.0 * f);
    int ix = int(c.x); int iy = int(c.y);
    float a = hash2(ix, iy), b = hash2(ix + 1, iy);
    float d = hash2(ix, iy + 1), e = hash2(ix + 1, iy + 1);
    return mix(mix(a, b, w.x), mix(d, e, w.x), w.y);
}}

float tri(float x) {{  // triangle wave in [-1, 1], period 1: a cheap sine
    return 1.0 - 4.0 * abs(fract(x) - 0.5);
}}

void main() {{
    vec3 n = normalize(v_normal);
    vec3 to_eye = normalize(u_eye - v_world);
    if (dot(n, to_eye) < 0.0) n = -n;  // two-sided: light the face the camera sees
    vec3 an = abs(n);
    vec2 st = an.z >= max(an.x, an.y) ? v_world.xy : (an.x >= an.y ? v_world.yz : v_world.xz);

    // cells (boards, tiles) with seams and a per-cell tint
    float sx = v_cells.x, sy = v_cells.y;
    float row = floor(st.y / sy);
    float along = st.x + v_cells.z * fract(row * {_f(GOLDEN)}) * sx;
    float col = floor(along / sx);
    float lx = along - col * sx, ly = st.y - row * sy;
    float edge = min(min(lx, sx - lx), min(ly, sy - ly));
    float tint = 1.0 + v_cells.w * (hash2(int(col), int(row)) - 0.5);
    // value noise and stripes (wood grain, or a weave)
    float n01 = vnoise(st * v_texture.x);
    float noise = v_texture.y * (n01 - 0.5);
    float sf = v_texture.z;
    float stripe = tri((st.y + v_gloss.x * n01) * sf) * mix(1.0, tri(st.x * sf), v_gloss.y);
    vec3 a = v_color * v_seam.w * (tint + noise + v_texture.w * stripe);
    if (edge < 0.5 * v_seam.x) a = mix(a * v_seam.y, {_vec3(SEAM_RGB)}, v_seam.z);

    vec3 light = {_vec3(LIGHT_DIR)};
    vec3 c = a * ({_f(AMBIENT)} + {_f(DIFFUSE)} * max(dot(n, light), 0.0));
    vec3 h = normalize(light + to_eye);
    float spec = max(dot(n, h), 0.0);
    for (int k = 0; k < {SPECULAR_SQUARINGS}; ++k) spec *= spec;
    c += vec3(v_gloss.z * spec + v_gloss.w * (1.0 - dot(n, to_eye)));
    f_color = vec4(clamp(c, 0.0, 1.0), 1.0);
    f_depth = dot(v_world - u_eye, u_forward);
    f_instance = v_instance;
}}
"""
"""The fragment shader's text with a ``{pattern}`` slot for how the material's Pattern arrives."""

_PATTERN_PLACEHOLDER = "{pattern}"

FRAGMENT_SHADER = _FRAGMENT_TEMPLATE.replace(_PATTERN_PLACEHOLDER, """flat in vec4 v_cells;
flat in vec4 v_seam;
flat in vec4 v_texture;
flat in vec4 v_gloss;""")
"""The generic fragment shader (with :data:`VERTEX_SHADER`): the Pattern arrives per face."""


def material_fragment_shader(material: int, instance: bool = True) -> str:
    """The fragment shader specialised to one material (with :data:`MATERIAL_VERTEX_SHADER`).

    The same formulas as :data:`FRAGMENT_SHADER`, with the Pattern as compile-time
    constants: the compiler folds the terms a material does not use (a factor 0 or 1, an
    addend 0), so plain faces skip the cells, noise and highlight. Depth and ids are the
    generic shader's bit for bit, colours too but for a rare last-bit rounding where a fold
    is not exact in floating point (``mix(a, b, 1.0) -> b``; ``tests/test_render.py``
    compares the two); llvmpipe shades a 960x540 frame ~20% faster drawn material by material.
    ``instance=False``: colour and depth only (the ids pass is :data:`INSTANCE_FRAGMENT_SHADER`)."""
    if not 0 <= material < NUM_MATERIALS:
        material = Material.PLAIN  # the generic shader's fallback for unknown ids
    text = _FRAGMENT_TEMPLATE.replace(_PATTERN_PLACEHOLDER, _pattern_constants(material))
    if not instance:  # colour and depth only (the ids come from INSTANCE_FRAGMENT_SHADER)
        for line in (_INSTANCE_OUTPUT, _INSTANCE_WRITE):
            if line not in text:
                raise AssertionError(f"fragment template lost {line!r}")
            text = text.replace(line, "")
    return text


TEXTURE_LAYER_PX = 256  # every texture is resampled to this square for the texture array


def texture_layers(textures: tuple[np.ndarray, ...], side: int = TEXTURE_LAYER_PX) -> np.ndarray:
    """(L, side, side, 3) uint8 for a GL texture array: each texture resampled (Lanczos)
    to one size, rows flipped so memory row 0 is uv's v = 0 (OpenGL's bottom-left origin)."""
    layers = np.empty((len(textures), side, side, 3), np.uint8)
    for k, t in enumerate(textures):
        image = Image.fromarray(np.ascontiguousarray(t[..., :3], np.uint8))
        layers[k] = np.asarray(image.resize((side, side), Image.Resampling.LANCZOS))[::-1]
    return layers


TEXTURED_VERTEX_SHADER = f"""
#version 330
{_VERTEX_OUT}
in vec2 in_uv;
in int in_layer;
out vec2 v_uv;
flat out int v_layer;
void main() {{
    v_uv = in_uv;
    v_layer = in_layer;
{_VERTEX_MAIN}
}}
"""
"""The vertex shader of :func:`textured_fragment_shader`: also passes uv and texture layer on."""

_ALBEDO_FROM_COLOR = "vec3 a = v_color * "
_TEXTURE_INPUTS = """uniform sampler2DArray u_textures;
in vec2 v_uv;
flat in int v_layer;
"""


def textured_fragment_shader(instance: bool = True) -> str:
    """:func:`material_fragment_shader` of ``Material.TEXTURED`` with the albedo read from
    the texture array (trilinear, mipmapped, repeating) where the vertex has a layer, and
    from the vertex colour where it has none (``layer`` -1: an untextured part)."""
    text = material_fragment_shader(Material.TEXTURED, instance=instance)
    for needle in (_ALBEDO_FROM_COLOR, "flat in int v_instance;\n"):
        if needle not in text:
            raise AssertionError(f"fragment template lost {needle!r}")
    text = text.replace("flat in int v_instance;\n", "flat in int v_instance;\n" + _TEXTURE_INPUTS)
    # sampled on every fragment, outside the branch: mipmap selection needs the uv
    # derivatives of the whole 2x2 pixel quad, undefined in non-uniform control flow
    sample = "vec3 texel = texture(u_textures, vec3(v_uv, float(max(v_layer, 0)))).rgb;\n    "
    return text.replace(_ALBEDO_FROM_COLOR, f"{sample}vec3 a = (v_layer >= 0 ? texel : v_color) * ")


_INSTANCE_OUTPUT = "layout(location = 2) out int f_instance;\n"
_INSTANCE_WRITE = "    f_instance = v_instance;\n"

INSTANCE_FRAGMENT_SHADER = """
#version 330
flat in int v_instance;
layout(location = 0) out int f_instance;
void main() {
    f_instance = v_instance;
}
"""
"""Instance ids alone (with :data:`MATERIAL_VERTEX_SHADER`): the faces drawn in the same order
as the colour pass see the same surfaces, so the ids are those of the three-target pass."""
