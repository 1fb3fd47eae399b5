"""Writes the USD stages Nimbus's USD tests and examples read, with Pixar's
own USD library (PyPI's `usd-core`), so that a real USD writer made them.

    python3 -m venv /tmp/usd && /tmp/usd/bin/pip install usd-core
    /tmp/usd/bin/python runtime/usd/tests/make_stages.py

Each stage states the TOML scene it must render identically to; the
mapping is in docs/usd.md. Re-run after changing this file and review the
diff of the .usda files it writes.
"""

import math
import os
import sys

from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdRender, UsdShade, UsdVol

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.normpath(os.path.join(HERE, "..", "..", ".."))
DATA = os.path.join(HERE, "data")


def new_stage(path, up="Y"):
    stage = Usd.Stage.CreateNew(path)
    UsdGeom.SetStageUpAxis(stage, up)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    return stage


def camera(stage, path, position, hfov_degrees, aperture=20.955):
    """A camera at `position` looking down -Z (its own axis), +Y up, with
    the horizontal field of view `hfov_degrees`."""
    cam = UsdGeom.Camera.Define(stage, path)
    cam.CreateHorizontalApertureAttr(aperture)
    cam.CreateVerticalApertureAttr(aperture)
    cam.CreateFocalLengthAttr(aperture / (2.0 * math.tan(math.radians(hfov_degrees) / 2.0)))
    cam.AddTranslateOp().Set(Gf.Vec3d(*position))
    return cam


def toward(direction):
    """A transform whose +Z axis is `direction` (a light's -Z, the way it
    shines, points away from it). The rows are Imath's row vectors: the
    third is the image of +Z, given exactly as `direction`."""
    z = Gf.Vec3d(*direction)
    x = Gf.Cross(Gf.Vec3d(0, 1, 0), z).GetNormalized()
    y = Gf.Cross(z, x)
    return Gf.Matrix4d(x[0], x[1], x[2], 0, y[0], y[1], y[2], 0, z[0], z[1], z[2], 0, 0, 0, 0, 1)


def cloud_volume(stage, path, file_path, material=None):
    vol = UsdVol.Volume.Define(stage, path)
    field = UsdVol.OpenVDBAsset.Define(stage, path + "/density")
    if isinstance(file_path, dict):
        for t, p in sorted(file_path.items()):
            field.CreateFilePathAttr().Set(Sdf.AssetPath(p), Usd.TimeCode(t))
    else:
        field.CreateFilePathAttr().Set(Sdf.AssetPath(file_path))
    field.CreateFieldNameAttr("density")
    vol.CreateFieldRelationship("density", field.GetPath())
    if material is not None:
        UsdShade.MaterialBindingAPI.Apply(vol.GetPrim()).Bind(material)
    return vol


def nimbus_material(stage, path, params, shader_id=None, source_asset=None):
    """A material whose volume output is a Nimbus shader: a library shader
    by `info:id`, or an .osl / .group file by `info:sourceAsset`."""
    mat = UsdShade.Material.Define(stage, path)
    sh = UsdShade.Shader.Define(stage, path + "/Volume")
    if shader_id is not None:
        sh.SetShaderId(shader_id)
    if source_asset is not None:
        sh.SetSourceAsset(Sdf.AssetPath(source_asset))
    for name, (kind, value) in params.items():
        sh.CreateInput(name, kind).Set(value)
    mat.CreateVolumeOutput().ConnectToSource(sh.ConnectableAPI(), "volume")
    return mat


def render_settings(stage, camera_path, resolution, product, nimbus):
    settings = UsdRender.Settings.Define(stage, "/Render/Settings")
    settings.CreateResolutionAttr(Gf.Vec2i(*resolution))
    settings.CreateCameraRel().SetTargets([camera_path])
    prim = settings.GetPrim()
    for key, (kind, value) in nimbus.items():
        prim.CreateAttribute("nimbus:" + key, kind).Set(value)
    if product is not None:
        p = UsdRender.Product.Define(stage, "/Render/Product")
        p.CreateProductNameAttr(product)
        settings.CreateProductsRel().SetTargets([p.GetPath()])
    return settings


def cloud64_lights(stage):
    # examples/cloud64.toml: a delta sun of irradiance 10 towards
    # (0.6666667, 0.6666667, 0.3333333) and a constant sky of radiance 0.1.
    sun = UsdLux.DistantLight.Define(stage, "/World/Sun")
    sun.CreateIntensityAttr(10.0)
    sun.CreateAngleAttr(0.0)
    sun.AddTransformOp().Set(toward((0.6666667, 0.6666667, 0.3333333)))
    sky = UsdLux.DomeLight.Define(stage, "/World/Sky")
    sky.CreateIntensityAttr(0.1)


def root_volume_material(stage):
    f = Sdf.ValueTypeNames.Float
    return nimbus_material(
        stage,
        "/World/Looks/Cloud",
        {
            "density_scale": (f, 20.0),
            "scattering_color": (Sdf.ValueTypeNames.Color3f, Gf.Vec3f(0.9)),
            "absorption_color": (Sdf.ValueTypeNames.Color3f, Gf.Vec3f(0.1)),
            "anisotropy": (f, 0.5),
        },
        shader_id="root_volume",
    )


def cloud64_example():
    """examples/cloud64.usda: examples/cloud64.toml, number for number."""
    path = os.path.join(REPO, "examples", "cloud64.usda")
    stage = new_stage(path)
    cloud_volume(stage, "/World/Cloud", "./data/cloud64_density.vdb", root_volume_material(stage))
    cloud64_lights(stage)
    camera(stage, "/World/Camera", (0.0, 0.0, 2.5), 30.0)
    i = Sdf.ValueTypeNames.Int
    render_settings(
        stage,
        "/World/Camera",
        (256, 256),
        "cloud64_usd.exr",
        {"spp": (i, 256), "seed": (i, 1), "max_volume_bounces": (i, 1)},
    )
    stage.GetRootLayer().Save()


def sequence_stage():
    """data/sequence.usda: a time-sampled filePath over frames 1-3
    (seq.0001.vdb .. seq.0003.vdb, which the test writes beside it)."""
    stage = new_stage(os.path.join(DATA, "sequence.usda"))
    stage.SetStartTimeCode(1)
    stage.SetEndTimeCode(3)
    files = {t: "./seq.%04d.vdb" % t for t in (1, 2, 3)}
    cloud_volume(stage, "/World/Cloud", files, root_volume_material(stage))
    cloud64_lights(stage)
    camera(stage, "/World/Camera", (0.0, 0.0, 2.5), 30.0)
    i = Sdf.ValueTypeNames.Int
    render_settings(stage, "/World/Camera", (32, 32), None, {"spp": (i, 4), "seed": (i, 1)})
    stage.GetRootLayer().Save()


def osl_stage():
    """data/osl_shader.usda: the volume's material is an .osl file by
    `info:sourceAsset`, its inputs the shader's parameters."""
    stage = new_stage(os.path.join(DATA, "osl_shader.usda"))
    f = Sdf.ValueTypeNames.Float
    mat = nimbus_material(
        stage,
        "/World/Looks/Tinted",
        {"density_scale": (f, 12.0), "tint": (Sdf.ValueTypeNames.Color3f, Gf.Vec3f(1.0, 0.6, 0.3))},
        source_asset="./tinted_smoke.osl",
    )
    cloud_volume(stage, "/World/Cloud", "../../../../examples/data/cloud64_density.vdb", mat)
    cloud64_lights(stage)
    camera(stage, "/World/Camera", (0.0, 0.0, 2.5), 30.0)
    i = Sdf.ValueTypeNames.Int
    render_settings(stage, "/World/Camera", (32, 32), None, {"spp": (i, 4), "seed": (i, 1)})
    stage.GetRootLayer().Save()


def main():
    os.makedirs(DATA, exist_ok=True)
    cloud64_example()
    sequence_stage()
    osl_stage()
    print("wrote the stages", file=sys.stderr)


if __name__ == "__main__":
    main()
