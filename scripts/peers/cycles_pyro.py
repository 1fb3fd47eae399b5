#!/usr/bin/env python3
"""One frame of `nimbus sim fire` rendered by Nimbus and by Blender Cycles 5.2, side by side (issue 27).

    BPY_PYTHON=../shared-bpy-venv/bin/python python3 scripts/peers/cycles_pyro.py FRAME.vdb
        [--res 320x400] [--spp 32] [--cycles-spp N] [--threads 2] [--seeds 2]
        [--equal-noise] [--scene scripts/peers/pyro_frame.toml] [--nimbus PATH]
        [--out docs/images] [--name fire] [--set key=value ...]

Run it from the project root after `cargo build --release` (the Nimbus binary defaults to
$CARGO_TARGET_DIR/release/nimbus, else target/release/nimbus). It re-runs itself under
BPY_PYTHON (a CPython 3.13 with bpy 5.2.3, numpy and Pillow; ../shared/peers/README.md), so
plain `python3` is fine as the launcher.

What it does:
1. Nimbus renders SCENE (default scripts/peers/pyro_frame.toml: the pyro library group on the
   frame, a ground plane, a distant light, a constant sky) with `--set volumes.0.file=FRAME`,
   `--res`, `--spp`, `--threads`, once per seed (--seeds, default 2: the second render only
   serves the noise estimate).
2. Cycles (CPU, --threads) renders the same scene, built from the TOML's own numbers (camera,
   plane, lights, bounces) and the pyro group's parameters (shaders/groups/pyro.group, then the
   TOML's `params`): the VDB as a Volume object with a Principled Volume. Density: the `density`
   grid times root.density_scale, Color = pyro.smoke_color, Absorption Color black (so
   sigma_s = D rho smoke_color, sigma_a = D rho (1 - smoke_color), exactly Nimbus's
   scattering/absorption colours with extinction 1), Anisotropy = root.anisotropy.
   Fire: Temperature <- Map Range(`temperature`, [temperature_min, temperature_max] ->
   [kelvin_min, kelvin_max], clamped), Blackbody Intensity 1 (Cycles' physical
   sigma T^4 brightness and its blackbody hue), and Blackbody Tint <- a 1-D lookup table of
   u = the normalized temperature that rescales Cycles' luminance at each u to Nimbus's
   (nimbus_pyro_emission: intensity * brightness(u)^contrast). Flame: Emission Color <- a
   Blackbody node at the flame's kelvin, Emission Strength <- flame * a second table (Nimbus's
   flame_intensity * flame * brightness(flame) over the Blackbody node's luminance).
   The target luminance comes from `nimbus shade` of the library function pyro.osl calls
   (exactly Nimbus's curve); Cycles' side is its closed form (blackbody luminance sigma T^4,
   sigma = 5.670373e-8 * 1e-6 / pi, at tint 1; Blackbody node luminance 1), checked each run
   by a tiny emission-only Cycles render of a unit slab whose temperature runs across the
   image (printed as measured / closed form; it also gives Cycles' hue). So the luminance of
   the emission matches at every temperature; the hue is each renderer's own blackbody (both
   Rec.709).
3. Prints a table (renderer, spp, wall time, Cycles' sync time (to its first Sample status), image
   size, estimated relative RMSE, efficiency), the time each would need at the other's noise,
   and writes OUT/side_by_side_NAME_{nimbus,cycles,pair}.png: both images from their linear
   EXRs through the same sRGB encoding (clamped, 8 bit), and the pair with a caption strip.

Noise: the same estimator for both, from two renders with different seeds (--seeds 2): per
pixel var = (Y1 - Y2)^2 / 2 of one render's luminance, over (Ymean^2 + eps^2) with Nimbus's
floor eps = 1e-3 x mean luminance, averaged, square root. Nimbus's own per-pixel estimate is
printed beside it. With --equal-noise, Cycles renders once more at the spp its noise
extrapolates to (rel RMSE ~ 1/sqrt(spp)) for Nimbus's noise, and that time is measured.

Frame convention: Nimbus is Y-up, Blender Z-up; Blender world = Rx(+90 deg) Nimbus world,
(x, y, z) -> (x, -z, y); the Volume object carries that rotation, everything else is placed
with the same map. Camera: Nimbus fov is horizontal -> sensor fit HORIZONTAL.
"""
import argparse
import json
import math
import os
import re
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
LUT_N = 1024
SB_SIGMA = 5.670373e-8 * 1e-6 / math.pi   # Cycles' Principled Volume blackbody
CALIB_SPP = int(os.environ.get('CYCLES_PYRO_CALIB_SPP', '64'))
LUM = (0.2126, 0.7152, 0.0722)   # Rec.709 luminance (Nimbus: 0.2125, 0.7154, 0.0721)
RELATIVE_FLOOR = 1e-3            # runtime/src/film/mod.rs


def ensure_bpy():
    try:
        import bpy  # noqa: F401
        return
    except ImportError:
        pass
    py = os.environ.get("BPY_PYTHON")
    if not py or not os.path.exists(py) or os.environ.get("CYCLES_PYRO_REEXEC"):
        sys.exit("cycles_pyro: cannot import bpy; set BPY_PYTHON to a python with bpy 5.2.x, numpy, Pillow")
    env = dict(os.environ, CYCLES_PYRO_REEXEC="1")
    sys.exit(subprocess.call([py, os.path.abspath(__file__)] + sys.argv[1:], env=env))


def bundled_site_packages():
    import importlib.util
    root = os.path.dirname(importlib.util.find_spec("bpy").origin)
    for ver in sorted(os.listdir(root)):
        d = os.path.join(root, ver, "python", "lib", "python%d.%d" % sys.version_info[:2], "site-packages")
        if os.path.isdir(d) and d not in sys.path:
            sys.path.append(d)


# ---------------------------------------------------------------------------------------------
# Scene numbers

def group_params(path):
    """{layer: {param: value}} of a .group file's `param TYPE NAME V... ;` lines."""
    out, pending = {}, {}
    for line in open(path):
        line = line.split("#")[0].strip().rstrip(";").strip()
        if not line:
            continue
        w = line.split()
        if w[0] == "param":
            vals = [float(x) for x in w[3:]]
            pending[w[2]] = vals[0] if len(vals) == 1 else vals
        elif w[0] == "shader":
            out[w[2]] = pending
            pending = {}
    return out


PYRO_OSL_DEFAULTS = {   # shaders/lib/pyro.osl and root_volume.osl defaults the group leaves alone
    "pyro": {"temperature_min": 300.0, "temperature_max": 2500.0, "kelvin_min": 300.0,
             "kelvin_max": 2500.0, "intensity": 10.0, "flame_intensity": 0.0, "contrast": 0.5,
             "adapt_kelvin": 1800.0, "adaptation": 0.0, "tint": 1.0, "smoke_color": 0.5,
             "extinction": 1.0},
    "root": {"density_scale": 1.0, "anisotropy": 0.0, "emission_scale": 1.0},
    "upres": {"amount": 0.0},
}


def scene_numbers(scene_path, vdb, res, sets):
    import tomllib
    with open(scene_path, "rb") as f:
        sc = tomllib.load(f)
    vol = sc["volumes"][0]
    group = vol["group"]
    gpath = group if os.path.exists(group) else os.path.join(ROOT, "shaders", "groups", group + ".group")
    p = {k: dict(v) for k, v in PYRO_OSL_DEFAULTS.items()}
    for layer, d in group_params(gpath).items():
        p.setdefault(layer, {}).update(d)
    for key, v in vol.get("params", {}).items():
        layer, name = key.split(".", 1) if "." in key else ("root", key)
        p.setdefault(layer, {})[name] = v
    for s in sets:   # --set volumes.0.params."pyro.x"=v is not parsed here; plain render keys are
        k, v = s.split("=", 1)
        m = re.fullmatch(r"render\.(max_surface_bounces|max_volume_bounces)", k)
        if m:
            sc["render"][m.group(1)] = int(v)
    if p["upres"].get("amount", 0.0) > 0.0:
        print("cycles_pyro: warning: upres.amount > 0 adds Nimbus-only detail; Cycles sees the plain grid",
              file=sys.stderr)
    for key in ("adaptation",):
        if p["pyro"].get(key, 0.0) != 0.0:
            print("cycles_pyro: warning: pyro.adaptation != 0 changes Nimbus's hue; Cycles keeps its blackbody hue",
                  file=sys.stderr)
    return sc, p


def tolist3(v):
    return [float(v)] * 3 if isinstance(v, (int, float)) else [float(x) for x in v]


def to_blender(v):
    """Nimbus (Y-up) -> Blender (Z-up) world: Rx(+90 deg), (x, y, z) -> (x, -z, y)."""
    return (v[0], -v[2], v[1])


# ---------------------------------------------------------------------------------------------
# Nimbus

def nimbus_render(a, vdb, seed, out_exr):
    cmd = [a.nimbus, "render", a.scene, "--set", "volumes.0.file=%s" % vdb, "--res", a.res,
           "--spp", str(a.spp), "--seed", str(seed), "--threads", str(a.threads), "-o", out_exr,
           "--set", "output.png=%s" % (os.path.splitext(out_exr)[0] + ".png"), "--plain"]
    for s in a.set:
        cmd += ["--set", s]
    p = subprocess.run(cmd, capture_output=True, text=True)
    text = p.stdout + p.stderr
    if p.returncode != 0:
        sys.exit("nimbus failed: %s\n%s" % (" ".join(cmd), text[-3000:]))
    t = float(re.search(r"^\s*render\s+([0-9.]+) s", text, re.M).group(1))
    tl = float(re.search(r"^\s*load\+build\s+([0-9.]+) s", text, re.M).group(1))
    m = re.search(r"rel\. RMSE\s+([0-9.]+)%", text)
    return {"time": t, "load": tl, "own_rel_rmse": float(m.group(1)) / 100 if m else None, "cmd": cmd}


def nimbus_targets(a, p, workdir):
    """Nimbus's emission luminance at u_i = (i + 0.5) / LUT_N, per unit intensity, by `nimbus shade`
    of the library function pyro.osl calls (nimbus_pyro_emission), and its RGB."""
    import numpy as np
    src = os.path.join(workdir, "pyro_probe.osl")
    with open(src, "w") as f:
        f.write('#include "nimbus_effects.h"\n'
                'shader pyro_probe(float kmin = 600.0, float kmax = 2300.0, float contrast = 0.5,\n'
                '                  float adapt_kelvin = 1800.0, float adaptation = 0.0, output color e = 0)\n'
                '{\n    e = nimbus_pyro_emission(P[0], kmin, kmax, 1.0, contrast, adapt_kelvin, adaptation);\n}\n')
    q = p["pyro"]
    cmd = [a.nimbus, "shade", src, "-I", os.path.join(ROOT, "shaders", "lib"), "--grid", str(LUT_N), "1",
           "--size", "1", "--json",
           "--param", "kmin=%r" % float(q["kelvin_min"]), "--param", "kmax=%r" % float(q["kelvin_max"]),
           "--param", "contrast=%r" % float(q["contrast"]), "--param", "adapt_kelvin=%r" % float(q["adapt_kelvin"]),
           "--param", "adaptation=%r" % float(q["adaptation"])]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    rows = [json.loads(l) for l in out.splitlines() if l.startswith("{")]
    rows.sort(key=lambda r: r["P"][0])
    rgb = np.array([r["outputs"]["e"] for r in rows], dtype=np.float64)
    assert len(rgb) == LUT_N, len(rgb)
    return rgb


# ---------------------------------------------------------------------------------------------
# Cycles

def cycles_common(sc, threads, w, h):
    cy = sc.cycles
    sc.render.engine = "CYCLES"
    cy.device = "CPU"
    cy.shading_system = False
    cy.use_adaptive_sampling = False
    cy.use_denoising = False
    cy.pixel_filter_type = "BOX"
    cy.filter_width = 1.0
    cy.sample_clamp_direct = 0.0
    cy.sample_clamp_indirect = 0.0
    cy.light_sampling_threshold = 0.0
    cy.use_light_tree = False
    cy.use_guiding = False
    cy.volume_biased = False      # null-scattering tracking, as Nimbus's default method
    cy.volume_step_rate = 1.0     # (used by biased ray marching only)
    cy.volume_max_steps = 1024
    sc.render.resolution_x, sc.render.resolution_y = w, h
    sc.render.resolution_percentage = 100
    sc.render.threads_mode = "FIXED"
    sc.render.threads = threads
    sc.render.film_transparent = False
    sc.view_settings.view_transform = "Standard"
    sc.view_settings.look = "None"
    sc.view_settings.exposure = 0.0
    sc.view_settings.gamma = 1.0
    im = sc.render.image_settings
    im.file_format = "OPEN_EXR"
    im.color_mode = "RGB"
    im.color_depth = "32"
    im.exr_codec = "ZIP"


def new_material(name):
    import bpy
    mat = bpy.data.materials.new(name)
    if mat.node_tree is None:
        mat.use_nodes = True
    nt = mat.node_tree
    for nd in list(nt.nodes):
        nt.nodes.remove(nd)
    return mat, nt


LUT_DIR = [tempfile.gettempdir()]


def lut_image(name, values):
    """A LUT_N x 1 float EXR (grey), sampled linearly at x = u: texel i holds u = (i + 0.5)/LUT_N.
    (Written to a file: a generated float image set from Python reads as black in Cycles.)"""
    import bpy
    import numpy as np
    import OpenImageIO as oiio
    path = os.path.join(LUT_DIR[0], name + ".exr")
    px = np.repeat(np.asarray(values, dtype=np.float32).reshape(1, LUT_N, 1), 3, axis=2)
    out = oiio.ImageOutput.create(path)
    out.open(path, oiio.ImageSpec(LUT_N, 1, 3, oiio.FLOAT))
    out.write_image(px)
    out.close()
    img = bpy.data.images.load(path, check_existing=False)
    img.colorspace_settings.name = "Non-Color"
    return img


def fire_nodes(nt, u_socket, p, bb_lut=None, em_lut=None, flame_socket=None, calib=None):
    """Principled Volume's fire inputs from u (normalized temperature, clamped to [0, 1]).
    calib: None (the scene), "bb" (blackbody only, tint 1) or "em" (Blackbody node emission only)."""
    q = p["pyro"]
    pv = nt.nodes["Principled Volume"]
    kel = nt.nodes.new("ShaderNodeMapRange")
    kel.clamp = True
    kel.inputs["From Min"].default_value = 0.0
    kel.inputs["From Max"].default_value = 1.0
    kel.inputs["To Min"].default_value = float(q["kelvin_min"])
    kel.inputs["To Max"].default_value = float(q["kelvin_max"])
    nt.links.new(u_socket, kel.inputs["Value"])
    pv.inputs["Temperature Attribute"].default_value = ""   # else Cycles multiplies T by the grid
    if calib != "em":
        nt.links.new(kel.outputs["Result"], pv.inputs["Temperature"])
        pv.inputs["Blackbody Intensity"].default_value = 1.0
    if bb_lut is not None:
        tex = lut_texture(nt, bb_lut, u_socket)
        nt.links.new(tex.outputs["Color"], pv.inputs["Blackbody Tint"])
    if calib == "em" or em_lut is not None:
        # flame: Emission Color = Blackbody(kelvin(flame)), Strength = flame * table(flame)
        src = u_socket if calib == "em" else flame_socket
        kf = kel if calib == "em" else nt.nodes.new("ShaderNodeMapRange")
        if calib != "em":
            kf.clamp = True
            kf.inputs["To Min"].default_value = float(q["kelvin_min"])
            kf.inputs["To Max"].default_value = float(q["kelvin_max"])
            nt.links.new(src, kf.inputs["Value"])
        bbn = nt.nodes.new("ShaderNodeBlackbody")
        nt.links.new(kf.outputs["Result"], bbn.inputs["Temperature"])
        nt.links.new(bbn.outputs["Color"], pv.inputs["Emission Color"])
        if calib == "em":
            pv.inputs["Emission Strength"].default_value = 1.0
        else:
            tex = lut_texture(nt, em_lut, src)
            mul = nt.nodes.new("ShaderNodeMath")
            mul.operation = "MULTIPLY"
            nt.links.new(src, mul.inputs[0])
            nt.links.new(tex.outputs["Color"], mul.inputs[1])
            nt.links.new(mul.outputs["Value"], pv.inputs["Emission Strength"])


def lut_texture(nt, img, u_socket):
    comb = nt.nodes.new("ShaderNodeCombineXYZ")
    nt.links.new(u_socket, comb.inputs["X"])
    comb.inputs["Y"].default_value = 0.5
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = img
    tex.interpolation = "Linear"
    tex.extension = "EXTEND"
    nt.links.new(comb.outputs["Vector"], tex.inputs["Vector"])
    return tex


def load_exr(path):
    import numpy as np
    import OpenImageIO as oiio  # bundled with bpy
    inp = oiio.ImageInput.open(path)
    if inp is None:
        raise IOError(oiio.geterror())
    spec = inp.spec()
    a = np.asarray(inp.read_image(oiio.FLOAT), dtype=np.float64)
    inp.close()
    return a.reshape(spec.height, spec.width, spec.nchannels)[:, :, :3]


def cycles_calibrate(p, threads, workdir):
    """Cycles' emission RGB at u_i = (i + 0.5) / LUT_N per unit length, for "bb" (Principled
    Volume blackbody, tint 1) and "em" (Emission Color = Blackbody node, Strength 1): an
    orthographic view through a unit slab, density 0, whose u runs along x; filter 0.01 px so each
    pixel is its centre's u."""
    import bpy
    out = {}
    for mode in ("bb", "em"):
        bpy.ops.wm.read_factory_settings(use_empty=True)
        sc = bpy.context.scene
        cycles_common(sc, threads, LUT_N, 1)
        sc.cycles.filter_width = 0.01
        sc.cycles.samples = CALIB_SPP
        sc.cycles.max_bounces = sc.cycles.volume_bounces = 0
        sc.world = bpy.data.worlds.new("black")
        sc.world.color = (0.0, 0.0, 0.0)     # a new world is 0.05 grey
        sc.world.use_nodes = True
        sc.world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0
        bpy.ops.mesh.primitive_cube_add(size=1.0)
        ob = bpy.context.active_object
        mat, nt = new_material("calib")
        pv = nt.nodes.new("ShaderNodeVolumePrincipled")
        pv.inputs["Density"].default_value = 0.0
        pv.inputs["Density Attribute"].default_value = ""
        pv.inputs["Blackbody Intensity"].default_value = 0.0
        pv.inputs["Emission Strength"].default_value = 0.0
        mo = nt.nodes.new("ShaderNodeOutputMaterial")
        nt.links.new(pv.outputs["Volume"], mo.inputs["Volume"])
        tc = nt.nodes.new("ShaderNodeTexCoord")
        sep = nt.nodes.new("ShaderNodeSeparateXYZ")
        nt.links.new(tc.outputs["Object"], sep.inputs["Vector"])
        add = nt.nodes.new("ShaderNodeMath")
        add.operation = "ADD"
        add.inputs[1].default_value = 0.5
        nt.links.new(sep.outputs["X"], add.inputs[0])
        fire_nodes(nt, add.outputs["Value"], p, calib=mode)
        ob.data.materials.append(mat)
        cam = bpy.data.cameras.new("cam")
        cam.type = "ORTHO"
        cam.sensor_fit = "HORIZONTAL"
        cam.ortho_scale = 1.0
        co = bpy.data.objects.new("cam", cam)
        co.location = (0.0, 0.0, 3.0)
        sc.collection.objects.link(co)
        sc.camera = co
        path = os.path.join(workdir, "calib_%s.exr" % mode)
        sc.render.filepath = path
        bpy.ops.render.render(write_still=True)
        out[mode] = load_exr(path)[0]
    return out["bb"], out["em"]


def cycles_scene(sc_toml, p, vdb, w, h, threads, bb_tab, em_tab):
    import bpy
    from mathutils import Matrix, Vector
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bb_lut, em_lut = lut_image("bb_table", bb_tab), lut_image("em_table", em_tab)
    sc = bpy.context.scene
    cycles_common(sc, threads, w, h)
    r = sc_toml["render"]
    cy = sc.cycles
    # Nimbus counts scattering vertices (max_volume_bounces 1 = single scattering); Cycles
    # counts bounces after the first vertex (volume_bounces 0 = single scattering).
    vb = max(int(r.get("max_volume_bounces", 64)) - 1, 0)
    sb = max(int(r.get("max_surface_bounces", 8)) - 1, 0)
    cy.volume_bounces = vb
    cy.diffuse_bounces = sb
    cy.glossy_bounces = cy.transmission_bounces = 0
    cy.max_bounces = vb + sb + 1
    cy.transparent_max_bounces = 64
    cy.min_light_bounces = int(r.get("rr_depth", 3))     # Russian roulette from there, as Nimbus's rr_depth
    cy.min_transparent_bounces = 64
    cy.caustics_reflective = cy.caustics_refractive = True
    cy.blur_glossy = 0.0

    # world: the constant sky
    sky = [l for l in sc_toml["lights"] if l["type"] == "sky"]
    world = bpy.data.worlds.new("sky")
    sc.world = world
    world.use_nodes = True
    bg = world.node_tree.nodes["Background"]
    rad = tolist3(sky[0]["radiance"]) if sky else [0.0] * 3
    bg.inputs["Color"].default_value = (*rad, 1.0)
    bg.inputs["Strength"].default_value = 1.0

    # sun(s)
    for i, l in enumerate(x for x in sc_toml["lights"] if x["type"] == "distant"):
        irr = tolist3(l.get("irradiance", 1.0))
        e = max(irr)
        sun = bpy.data.lights.new("sun%d" % i, "SUN")
        sun.energy = e
        sun.color = tuple(c / e for c in irr) if e > 0 else (1.0, 1.0, 1.0)
        sun.angle = math.radians(float(l.get("angular_diameter", 0.0)))
        so = bpy.data.objects.new("sun%d" % i, sun)
        so.rotation_mode = "QUATERNION"   # a sun shines along its local -z: +z towards the light
        so.rotation_quaternion = Vector(to_blender(l["direction"])).normalized().to_track_quat("Z", "Y")
        sc.collection.objects.link(so)
    others = [l["type"] for l in sc_toml["lights"] if l["type"] not in ("sky", "distant")]
    if others:
        sys.exit("cycles_pyro: lights %s are not mapped to Cycles" % others)

    # ground plane(s): a large Lambertian quad (Nimbus's plane is infinite)
    for i, s in enumerate(sc_toml.get("surfaces", [])):
        if s["type"] != "plane":
            sys.exit("cycles_pyro: surface type %s is not mapped to Cycles" % s["type"])
        import bmesh
        me = bpy.data.meshes.new("plane%d" % i)
        bm = bmesh.new()
        bmesh.ops.create_grid(bm, x_segments=1, y_segments=1, size=1000.0)
        bm.to_mesh(me)
        bm.free()
        ob = bpy.data.objects.new("plane%d" % i, me)
        n = Vector(to_blender(s["normal"])).normalized()
        ob.rotation_mode = "QUATERNION"
        ob.rotation_quaternion = n.to_track_quat("Z", "Y")
        ob.location = to_blender(s["point"])
        mat, nt = new_material("ground%d" % i)
        df = nt.nodes.new("ShaderNodeBsdfDiffuse")
        df.inputs["Color"].default_value = (*tolist3(s.get("albedo", 0.5)), 1.0)
        df.inputs["Roughness"].default_value = 0.0
        mo = nt.nodes.new("ShaderNodeOutputMaterial")
        nt.links.new(df.outputs["BSDF"], mo.inputs["Surface"])
        me.materials.append(mat)
        sc.collection.objects.link(ob)

    # the fire
    vol = bpy.data.volumes.new("fire")
    vol.filepath = vdb
    vol.render.precision = "FULL"
    vol.render.clipping = 0.0
    vol.render.space = "OBJECT"
    ob = bpy.data.objects.new("fire", vol)
    ob.rotation_euler = (math.pi / 2, 0.0, 0.0)    # Y-up grid in a Z-up world
    sc.collection.objects.link(ob)
    mat, nt = new_material("pyro")
    mat.cycles.volume_interpolation = "LINEAR"
    pv = nt.nodes.new("ShaderNodeVolumePrincipled")
    q, root = p["pyro"], p["root"]
    smoke = tolist3(q["smoke_color"])
    ext = float(q["extinction"])
    pv.inputs["Density"].default_value = float(root["density_scale"]) * ext
    pv.inputs["Density Attribute"].default_value = "density"
    pv.inputs["Color"].default_value = (*smoke, 1.0)
    pv.inputs["Color Attribute"].default_value = ""
    pv.inputs["Absorption Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    pv.inputs["Anisotropy"].default_value = float(root["anisotropy"])
    pv.inputs["Emission Strength"].default_value = 0.0
    pv.inputs["Blackbody Intensity"].default_value = 0.0
    mo = nt.nodes.new("ShaderNodeOutputMaterial")
    nt.links.new(pv.outputs["Volume"], mo.inputs["Volume"])
    ta = nt.nodes.new("ShaderNodeAttribute")
    ta.attribute_type = "GEOMETRY"
    ta.attribute_name = "temperature"
    u = nt.nodes.new("ShaderNodeMapRange")
    u.clamp = True
    u.inputs["From Min"].default_value = float(q["temperature_min"])
    u.inputs["From Max"].default_value = float(q["temperature_max"])
    nt.links.new(ta.outputs["Fac"], u.inputs["Value"])
    fl = nt.nodes.new("ShaderNodeAttribute")
    fl.attribute_type = "GEOMETRY"
    fl.attribute_name = "flame"
    flc = nt.nodes.new("ShaderNodeClamp")
    nt.links.new(fl.outputs["Fac"], flc.inputs["Value"])
    fire_nodes(nt, u.outputs["Result"], p, bb_lut=bb_lut,
               em_lut=em_lut if float(q["flame_intensity"]) > 0 else None, flame_socket=flc.outputs["Result"])
    vol.materials.append(mat)

    # camera: look_at frame, Nimbus camera space = Blender's (-z forward, +y up)
    c = sc_toml["camera"]
    pos = Vector(to_blender(c["position"]))
    f = (Vector(to_blender(c["look_at"])) - pos).normalized()
    up = Vector(to_blender(c.get("up", [0, 1, 0])))
    x = f.cross(up).normalized()
    y = x.cross(f)
    rot = Matrix((x, y, -f)).transposed()
    cam = bpy.data.cameras.new("cam")
    cam.type = "PERSP"
    cam.sensor_fit = "HORIZONTAL"
    cam.angle = math.radians(float(c["fov"]))
    cam.clip_start = 0.01
    cam.clip_end = 10000.0
    co = bpy.data.objects.new("cam", cam)
    co.matrix_world = Matrix.Translation(pos) @ rot.to_4x4()
    sc.collection.objects.link(co)
    sc.camera = co
    return sc


STATS = []


def _on_stats(text):
    STATS.append((time.perf_counter(), str(text)))


def cycles_render(sc, path, spp, seed):
    """(wall s, sync s): sync = until Cycles' first `Sample` status (scene sync, VDB load, BVH,
    volume majorants), from bpy's render_stats handler."""
    import bpy
    sc.cycles.samples = spp
    sc.cycles.seed = seed
    sc.render.filepath = path
    if _on_stats not in bpy.app.handlers.render_stats:
        bpy.app.handlers.render_stats.append(_on_stats)
    del STATS[:]
    t0 = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    wall = time.perf_counter() - t0
    first = [t for t, x in STATS if "Sample" in x]
    return wall, (first[0] - t0) if first else float("nan")


# ---------------------------------------------------------------------------------------------
# Images and noise

def luminance(img):
    return img[..., 0] * LUM[0] + img[..., 1] * LUM[1] + img[..., 2] * LUM[2]


def two_seed_rel_rmse(a, b):
    """Relative RMSE of ONE of two equal-spp renders a, b (Nimbus's definition, module docs)."""
    import numpy as np
    ya, yb = luminance(a), luminance(b)
    y = 0.5 * (ya + yb)
    eps = RELATIVE_FLOOR * max(y.mean(), 0.0)
    var = 0.5 * (ya - yb) ** 2
    return float(np.sqrt(np.mean(var / (y * y + eps * eps + 1e-30))))


def to_srgb8(img):
    import numpy as np
    x = np.clip(img, 0.0, 1.0)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return (np.clip(s * 255.0 + 0.5, 0, 255)).astype(np.uint8)


def save_png(img, path):
    from PIL import Image
    Image.fromarray(to_srgb8(img)).save(path, optimize=True)


def save_pair(a, b, captions, path):
    from PIL import Image, ImageDraw, ImageFont
    A, B = Image.fromarray(to_srgb8(a)), Image.fromarray(to_srgb8(b))
    gap, strip = 4, 18
    W, H = A.width + gap + B.width, max(A.height, B.height) + strip
    out = Image.new("RGB", (W, H), (0, 0, 0))
    out.paste(A, (0, strip))
    out.paste(B, (A.width + gap, strip))
    d = ImageDraw.Draw(out)
    font = ImageFont.load_default()
    d.text((4, 3), captions[0], fill=(230, 230, 230), font=font)
    d.text((A.width + gap + 4, 3), captions[1], fill=(230, 230, 230), font=font)
    out.save(path, optimize=True)


# ---------------------------------------------------------------------------------------------

def main():
    ensure_bpy()
    bundled_site_packages()
    import bpy
    import numpy as np
    target = os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target"))
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("vdb", help="the frame, e.g. examples/data/sim/fire.0040.vdb")
    ap.add_argument("--res", default="320x400", help="WxH")
    ap.add_argument("--spp", type=int, default=32)
    ap.add_argument("--cycles-spp", type=int, default=None, help="default: --spp")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seeds", type=int, default=2, choices=(1, 2), help="2: a second render per renderer for the noise")
    ap.add_argument("--equal-noise", action="store_true", help="also render Cycles at Nimbus's noise")
    ap.add_argument("--scene", default=os.path.join(HERE, "pyro_frame.toml"))
    ap.add_argument("--nimbus", default=os.path.join(target, "release", "nimbus"))
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "images"))
    ap.add_argument("--name", default="fire")
    ap.add_argument("--set", action="append", default=[], help="passed to nimbus render --set")
    ap.add_argument("--keep", default=None, help="keep the EXRs in this folder")
    a = ap.parse_args()
    vdb = os.path.abspath(a.vdb)
    w, h = (int(x) for x in a.res.lower().split("x"))
    cspp = a.cycles_spp or a.spp
    sc_toml, p = scene_numbers(a.scene, vdb, (w, h), a.set)
    work = a.keep or tempfile.mkdtemp(prefix="cycles-pyro-")
    os.makedirs(work, exist_ok=True)
    LUT_DIR[0] = work
    os.makedirs(a.out, exist_ok=True)
    log = lambda s: print("cycles_pyro: " + s, file=sys.stderr, flush=True)  # noqa: E731

    # --- Nimbus
    nim, nimg = [], []
    for k in range(a.seeds):
        exr = os.path.join(work, "nimbus_%d.exr" % k)
        r = nimbus_render(a, vdb, 1 + k, exr)
        nim.append(r)
        nimg.append(load_exr(exr))
        log("nimbus seed %d: %.2f s, own rel RMSE %s" % (k + 1, r["time"], r["own_rel_rmse"]))

    # --- emission calibration
    q = p["pyro"]
    tgt = nimbus_targets(a, p, work)                    # per unit intensity
    t_cal = time.perf_counter()
    c_bb, c_em = cycles_calibrate(p, a.threads, work)
    t_cal = time.perf_counter() - t_cal
    escale = float(p["root"]["emission_scale"])
    tint = q["tint"]
    tint_l = float(np.dot(tolist3(tint), LUM))
    ty = luminance(tgt)
    u = (np.arange(LUT_N) + 0.5) / LUT_N
    kel = float(q["kelvin_min"]) + u * (float(q["kelvin_max"]) - float(q["kelvin_min"]))
    # Cycles' emission estimate is stochastic (the calibration image is noisy, ~10% at 64 spp),
    # so the tables use the closed forms it confirms: Principled Volume blackbody luminance
    # sigma T^4 with sigma = 5.670373e-8 * 1e-6 / pi (Blackbody Intensity 1, tint 1), and a
    # Blackbody node colour of luminance 1.
    bb_y = SB_SIGMA * kel ** 4
    em_y = np.ones(LUT_N)
    m_bb = luminance(c_bb) / bb_y
    m_em = luminance(c_em) / em_y
    log("calibration check (measured / closed form, mean and sd over the u range): blackbody %.3f +- %.3f, "
        "Blackbody node %.3f +- %.3f" % (m_bb.mean(), m_bb.std(), m_em.mean(), m_em.std()))
    ok_bb, ok_em = bb_y > 1e-12, em_y > 1e-12
    bb_tab = np.where(ok_bb, float(q["intensity"]) * escale * tint_l * ty / np.where(ok_bb, bb_y, 1.0), 0.0)
    em_tab = np.where(ok_em, float(q["flame_intensity"]) * escale * tint_l * ty / np.where(ok_em, em_y, 1.0), 0.0)
    chroma = []
    for uu in (0.3, 0.5, 0.7, 1.0):
        i = min(int(uu * LUT_N), LUT_N - 1)
        nr = tgt[i] / max(ty[i], 1e-30)
        cr = c_bb[i] / max(luminance(c_bb[i]), 1e-30)
        chroma.append({"u": round(float(u[i]), 3), "kelvin": round(float(kel[i])),
                       "nimbus_rgb_per_lum": [round(float(x), 3) for x in nr],
                       "cycles_rgb_per_lum": [round(float(x), 3) for x in cr],
                       "cycles_bb_lum_tint1": float(bb_y[i]), "table": float(bb_tab[i])})
    log("calibration %.1f s; hue (RGB / luminance) Nimbus vs Cycles: %s" % (t_cal, json.dumps(chroma)))

    # --- Cycles
    sc = cycles_scene(sc_toml, p, vdb, w, h, a.threads, bb_tab, em_tab)
    t_warm, _ = cycles_render(sc, os.path.join(work, "cycles_warm.exr"), 1, 999)
    cyc, cimg, syncs = [], [], []
    for k in range(a.seeds):
        exr = os.path.join(work, "cycles_%d.exr" % k)
        t, ts = cycles_render(sc, exr, cspp, 1 + k)
        cyc.append(t)
        syncs.append(ts)
        cimg.append(load_exr(exr))
        log("cycles seed %d: %.2f s (sync %.2f s; 1-spp warm-up %.2f s)" % (k + 1, t, ts, t_warm))
    t_sync = syncs[int(np.argmin(cyc))]

    # --- noise, table
    rows = []
    nt_ = nim[0]["time"]
    n_rel = two_seed_rel_rmse(nimg[0], nimg[1]) if a.seeds == 2 else None
    c_rel = two_seed_rel_rmse(cimg[0], cimg[1]) if a.seeds == 2 else None
    c_wall = min(cyc)
    c_samp = max(c_wall - t_sync, 1e-3)
    rows.append({"renderer": "Nimbus", "spp": a.spp, "wall_s": nt_, "sync_s": nim[0]["load"],
                 "size": "%dx%d" % (w, h), "rel_rmse": n_rel, "own_rel_rmse": nim[0]["own_rel_rmse"]})
    rows.append({"renderer": "Cycles %s" % bpy.app.version_string, "spp": cspp, "wall_s": c_wall,
                 "sync_s": t_sync, "size": "%dx%d" % (w, h), "rel_rmse": c_rel, "own_rel_rmse": None})
    extra = None
    if a.equal_noise and n_rel and c_rel:
        spp_eq = max(1, int(round(cspp * (c_rel / n_rel) ** 2)))
        exr = os.path.join(work, "cycles_eq.exr")
        t, _ = cycles_render(sc, exr, spp_eq, 77)
        extra = {"renderer": "Cycles at Nimbus's noise", "spp": spp_eq, "wall_s": t, "sync_s": t_sync,
                 "size": "%dx%d" % (w, h), "rel_rmse": c_rel * math.sqrt(cspp / spp_eq), "own_rel_rmse": None,
                 "note": "rel RMSE extrapolated from the %d-spp pair" % cspp}
        rows.append(extra)
    for r in rows:
        if r["rel_rmse"]:
            t = r["wall_s"] if r["renderer"] == "Nimbus" else max(r["wall_s"] - t_sync, 1e-3)
            r["efficiency"] = 1.0 / (r["rel_rmse"] ** 2 * t)

    # --- pictures
    np_ = os.path.join(a.out, "side_by_side_%s_nimbus.png" % a.name)
    cp_ = os.path.join(a.out, "side_by_side_%s_cycles.png" % a.name)
    pp_ = os.path.join(a.out, "side_by_side_%s_pair.png" % a.name)
    save_png(nimg[0], np_)
    save_png(cimg[0], cp_)
    save_pair(nimg[0], cimg[0], ["Nimbus  %d spp  %.1f s" % (a.spp, nt_),
                                 "Cycles %s  %d spp  %.1f s" % (bpy.app.version_string, cspp, c_wall)], pp_)
    mn, mc = nimg[0].reshape(-1, 3).mean(0), cimg[0].reshape(-1, 3).mean(0)

    print("frame %s, %dx%d, %d threads, load1 %.2f" % (vdb, w, h, a.threads, os.getloadavg()[0]))
    print("| renderer | spp | wall s | sync s | sampling s | image | rel RMSE (2 seeds) | Nimbus's own estimate | 1/(RMSE^2 t_sampling) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        samp = r["wall_s"] if r["renderer"] == "Nimbus" else r["wall_s"] - t_sync
        print("| %s | %d | %.2f | %.2f | %.2f | %s | %s | %s | %s |" % (
            r["renderer"], r["spp"], r["wall_s"], r["sync_s"], samp, r["size"],
            "%.4f" % r["rel_rmse"] if r["rel_rmse"] else "-",
            "%.4f" % r["own_rel_rmse"] if r["own_rel_rmse"] else "-",
            "%.1f" % r["efficiency"] if r.get("efficiency") else "-"))
    print("Nimbus wall = its `render` line (load+build = the sync column, not included); Cycles wall = "
          "bpy.ops.render.render, sync = until its first Sample status (scene sync, VDB load, BVH, volume majorants; included in wall).")
    if n_rel and c_rel:
        ts = c_samp * (c_rel / n_rel) ** 2
        print("Cycles at Nimbus's noise (extrapolated): %.0f spp, %.1f s sampling + %.1f s sync; "
              "Nimbus at Cycles' noise: %.0f spp, %.1f s" % (
                  cspp * (c_rel / n_rel) ** 2, ts, t_sync, a.spp * (n_rel / c_rel) ** 2, nt_ * (n_rel / c_rel) ** 2))
    print("mean RGB: Nimbus %s, Cycles %s (Cycles/Nimbus %s)" % (
        " ".join("%.4f" % x for x in mn), " ".join("%.4f" % x for x in mc),
        " ".join("%.3f" % x for x in mc / np.maximum(mn, 1e-12))))
    print("wrote %s, %s, %s (%d, %d, %d bytes)" % (np_, cp_, pp_, os.path.getsize(np_), os.path.getsize(cp_),
                                                    os.path.getsize(pp_)))
    print("nimbus: " + " ".join(nim[0]["cmd"]))
    with open(os.path.join(work, "results.json"), "w") as f:
        json.dump({"rows": rows, "chroma": chroma, "calibration_s": t_cal, "mean_nimbus": mn.tolist(),
                   "mean_cycles": mc.tolist()}, f, indent=1)


if __name__ == "__main__":
    main()
