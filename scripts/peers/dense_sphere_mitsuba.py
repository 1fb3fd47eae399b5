"""examples/dense_sphere.toml as a Mitsuba 3 scene dict, built from the TOML's own numbers.

    from dense_sphere_mitsuba import load_nimbus_scene, scene_dict, write_vol
    s = load_nimbus_scene("examples/dense_sphere.toml")
    write_vol(s, "/tmp/density.vol")
    d = scene_dict(s, "/tmp/density.vol", max_depth=64, spp=64)

Only the keys examples/dense_sphere.toml uses are accepted (anything else is an error naming the
key), so the two renderers cannot silently mean different things. What each Nimbus number means
in Mitsuba:

* camera: Nimbus `fov` is the full horizontal field of view -> `perspective` with
  fov_axis "x"; `look_at`/`up` -> `to_world = look_at(...)`; a pixel is the plain average over
  its square (Nimbus's box filter, uniform jitter) -> `rfilter box` (radius 0.5 px).
* medium: the raw volume's voxel i has its centre at min + (i + 0.5) (max - min) / n
  (runtime/src/io/raw.rs), which is Mitsuba's `gridvolume` over local [0,1]^3 (cell-centred
  texture) with `to_world = translate(min) scale(max - min)`; trilinear both; Nimbus clamps to
  the edge voxel like `wrap_mode clamp` (the field's outer layer is 0 anyway). root_volume:
  sigma_s = scattering_color * density_scale * density, sigma_a = absorption_color *
  density_scale * density. With scattering + absorption colour equal to the same grey per
  channel c (checked), sigma_t = c * density_scale * density is grey and the albedo is
  scattering_color / c -> `heterogeneous` with sigma_t grid, scale c * density_scale, rgb
  albedo, HG g = anisotropy. The medium fills a null-BSDF `cube` scaled onto the box (Nimbus's
  media have index-matched, invisible boundaries).
* sphere light: Nimbus emits radiance L outward from the sphere's surface, and its surface is
  opaque and does not reflect (integrator docs: "surfaces of area lights are black"): every
  ray that meets it ends there -> a `sphere` shape with an `area` emitter of radiance L and an
  explicit black `diffuse` BSDF. (Mitsuba 3.9.1's default BSDF for an emitter shape renders
  bit for bit the same, so it does not reflect either; a `null` BSDF would differ: rays then
  pass through the light, which is no longer an occluder, and the image is brighter: measured
  +0.56/+0.42/+0.23% R/G/B outside the light's pixels with multiple scattering.) The shape has
  no interior/exterior media, so rays keep the box's medium up to its surface in both
  renderers, and neither renderer ever reaches the medium inside it.
* sky: constant radiance, visible to camera rays -> `constant` emitter, hide_emitters False.
* bounces: Nimbus max_volume_bounces B allows B scattering vertices; Mitsuba max_depth D allows
  D - 1 -> D = B + 1 (single scattering: B = 1, D = 2).
"""
import json
import math
import os
import struct
import tomllib

ALLOWED = {
    "render": {"resolution", "spp", "seed", "max_volume_bounces"},
    "output": {"exr", "png"},
    "camera": {"position", "look_at", "up", "fov"},
    "volumes": {"shader", "file", "params"},
    "params": {"density_scale", "scattering_color", "absorption_color", "anisotropy"},
    "sphere": {"type", "center", "radius", "radiance"},
    "sky": {"type", "radiance"},
}


def _rgb(v, what):
    if isinstance(v, (int, float)):
        return [float(v)] * 3
    if isinstance(v, list) and len(v) == 3 and all(isinstance(x, (int, float)) for x in v):
        return [float(x) for x in v]
    raise ValueError(f"{what}: expected a number or [r, g, b], got {v!r}")


def _only(table, allowed, where):
    extra = set(table) - allowed
    if extra:
        raise ValueError(f"{where}: key(s) {sorted(extra)} have no Mitsuba translation here")


def load_nimbus_scene(path):
    """The numbers of a dense_sphere-style Nimbus scene, validated, plus the raw volume's sidecar."""
    path = os.path.abspath(path)
    with open(path, "rb") as f:
        t = tomllib.load(f)
    _only(t, {"render", "output", "camera", "volumes", "lights"}, path)
    for k in ("render", "output", "camera"):
        _only(t.get(k, {}), ALLOWED[k], f"{path} [{k}]")
    if len(t.get("volumes", [])) != 1:
        raise ValueError(f"{path}: expected exactly one [[volumes]]")
    vol = t["volumes"][0]
    _only(vol, ALLOWED["volumes"], f"{path} [[volumes]]")
    if vol.get("shader") != "root_volume":
        raise ValueError(f"{path}: the volume must use shader root_volume")
    params = vol.get("params", {})
    _only(params, ALLOWED["params"], f"{path} [[volumes]].params")
    scat = _rgb(params.get("scattering_color", 0.8), "scattering_color")
    absorb = _rgb(params.get("absorption_color", 0.1), "absorption_color")
    ext = [s + a for s, a in zip(scat, absorb)]
    if max(ext) - min(ext) > 1e-6 * max(ext):
        raise ValueError(f"{path}: scattering + absorption colour {ext} is not grey; Mitsuba's "
                         "heterogeneous medium here takes one sigma_t grid")
    sphere, sky = None, None
    for l in t.get("lights", []):
        kind = l.get("type")
        if kind not in ("sphere", "sky"):
            raise ValueError(f"{path}: light type {kind!r} has no translation here")
        _only(l, ALLOWED[kind], f"{path} [[lights]] {kind}")
        if kind == "sphere":
            if sphere:
                raise ValueError(f"{path}: one sphere light only")
            sphere = {"center": [float(x) for x in l["center"]], "radius": float(l["radius"]),
                      "radiance": _rgb(l.get("radiance", 1.0), "radiance")}
        else:
            sky = _rgb(l.get("radiance", 1.0), "sky radiance")
    if sphere is None:
        raise ValueError(f"{path}: no sphere light")
    raw_path = os.path.join(os.path.dirname(path), vol["file"])
    with open(os.path.splitext(raw_path)[0] + ".json") as f:
        meta = json.load(f)
    if meta.get("dtype") not in ("float16", "float32") or meta.get("endianness", "little") != "little":
        raise ValueError(f"{raw_path}: expected little-endian float16/float32 data")
    r = t.get("render", {})
    cam = t["camera"]
    return {
        "path": path,
        "resolution": r.get("resolution", [320, 240]),
        "spp": r.get("spp", 16),
        "max_volume_bounces": r.get("max_volume_bounces", 64),
        "camera": {"position": cam["position"], "look_at": cam["look_at"],
                   "up": cam.get("up", [0.0, 1.0, 0.0]), "fov": float(cam.get("fov", 40.0))},
        "raw": raw_path, "raw_meta": meta,
        "sigma_t_scale": ext[0] * float(params.get("density_scale", 1.0)),
        "albedo": [s / e for s, e in zip(scat, ext)],
        "g": float(params.get("anisotropy", 0.0)),
        "sphere": sphere,
        "sky": sky,
    }


def write_vol(s, out):
    """Mitsuba's .vol grid (binary v3, float32, one channel, x fastest) from the raw volume."""
    import numpy as np
    meta = s["raw_meta"]
    nx, ny, nz = meta["dims"]
    dt = "<f2" if meta["dtype"] == "float16" else "<f4"
    d = np.fromfile(s["raw"], dtype=dt)
    if d.size != nx * ny * nz:
        raise ValueError(f"{s['raw']}: {d.size} values, dims {meta['dims']} need {nx * ny * nz}")
    lo, hi = meta["world_bounds_min"], meta["world_bounds_max"]
    tmp = out + ".tmp"
    with open(tmp, "wb") as f:
        f.write(b"VOL" + struct.pack("<B", 3) + struct.pack("<i", 1) + struct.pack("<iii", nx, ny, nz)
                + struct.pack("<i", 1) + struct.pack("<6f", *lo, *hi))
        # float16 -> float32 is exact: both renderers see the same voxel values.
        f.write(d.astype("<f4").tobytes(order="C"))
    os.replace(tmp, out)
    return out


def scene_dict(s, vol_path, max_depth=None, spp=64, seed=0):
    import mitsuba as mi
    T = mi.ScalarTransform4f
    meta = s["raw_meta"]
    lo, hi = meta["world_bounds_min"], meta["world_bounds_max"]
    size = [b - a for a, b in zip(lo, hi)]
    centre = [(a + b) / 2 for a, b in zip(lo, hi)]
    depth = s["max_volume_bounces"] + 1 if max_depth is None else max_depth
    w, h = s["resolution"]
    cam = s["camera"]
    medium = {
        "type": "heterogeneous",
        "sigma_t": {"type": "gridvolume", "filename": vol_path, "filter_type": "trilinear",
                    "wrap_mode": "clamp", "to_world": T().translate(lo).scale(size)},
        "scale": s["sigma_t_scale"],
        "albedo": {"type": "constvolume", "value": {"type": "rgb", "value": s["albedo"]}},
        "phase": {"type": "hg", "g": s["g"]},
        # Grey sigma_t: the non-spectral delta-tracking path (the same estimator here).
        "has_spectral_extinction": False,
    }
    sp = s["sphere"]
    d = {
        "type": "scene",
        "integrator": {"type": "volpath", "max_depth": depth, "rr_depth": 5, "hide_emitters": False},
        "sensor": {
            "type": "perspective", "fov": cam["fov"], "fov_axis": "x",
            "near_clip": 0.01, "far_clip": 100.0,
            "to_world": T().look_at(origin=cam["position"], target=cam["look_at"], up=cam["up"]),
            "film": {"type": "hdrfilm", "width": w, "height": h, "rfilter": {"type": "box"},
                     "pixel_format": "rgb", "component_format": "float32"},
            "sampler": {"type": "independent", "sample_count": spp, "seed": seed},
        },
        "box": {"type": "cube", "to_world": T().translate(centre).scale([x / 2 for x in size]),
                "bsdf": {"type": "null"}, "interior": medium},
        "light": {"type": "sphere", "center": sp["center"], "radius": sp["radius"],
                  "emitter": {"type": "area", "radiance": {"type": "rgb", "value": sp["radiance"]}},
                  "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": 0.0}}},
    }
    if s["sky"] is not None and max(s["sky"]) > 0:
        d["sky"] = {"type": "constant", "radiance": {"type": "rgb", "value": s["sky"]}}
    return d


def light_mask(s, margin_px=1.5):
    """Pixels whose square may see the sphere light directly (numpy bool array [h, w]): the
    angle between the pixel-centre ray and the light's centre is below the sphere's angular
    radius plus `margin_px` pixel diagonals. Nimbus's camera: horizontal fov, +y up, row 0 at
    the top, pixel centres at (i + 0.5) / w across the film."""
    import numpy as np
    w, h = s["resolution"]
    cam = s["camera"]
    o = np.array(cam["position"], float)
    fwd = np.array(cam["look_at"], float) - o
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, np.array(cam["up"], float))
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    tx = math.tan(math.radians(cam["fov"]) / 2)
    ty = tx * h / w
    xs = ((np.arange(w) + 0.5) / w * 2 - 1) * tx
    ys = (1 - (np.arange(h) + 0.5) / h * 2) * ty
    dirs = fwd[None, None, :] + xs[None, :, None] * right + ys[:, None, None] * up
    dirs /= np.linalg.norm(dirs, axis=2, keepdims=True)
    c = np.array(s["sphere"]["center"], float) - o
    dist = np.linalg.norm(c)
    ang = np.arccos(np.clip(dirs @ (c / dist), -1, 1))
    pix = 2 * tx / w * math.sqrt(2)
    return ang < math.asin(min(1.0, s["sphere"]["radius"] / dist)) + margin_px * pix
