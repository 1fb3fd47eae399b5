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
    # openusd 0.6 reads asset-valued time samples from .usdc but not .usda:
    # the test reads this binary copy (the .usda is its reviewable text).
    stage.GetRootLayer().Export(os.path.join(DATA, "sequence.usdc"))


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
    cloud_volume(stage, "/World/Cloud", CLOUD, mat)
    cloud64_lights(stage)
    camera(stage, "/World/Camera", (0.0, 0.0, 2.5), 30.0)
    i = Sdf.ValueTypeNames.Int
    render_settings(stage, "/World/Camera", (32, 32), None, {"spp": (i, 4), "seed": (i, 1)})
    stage.GetRootLayer().Save()
    stage.GetRootLayer().Export(os.path.join(DATA, "osl_shader.usdc"))


CLOUD = "../../../../examples/data/cloud64_density.vdb"


def bad_stages():
    """data/bad_*.usda: one mistake each; the tests check the message."""

    def base(name):
        stage = new_stage(os.path.join(DATA, name))
        camera(stage, "/World/Camera", (0.0, 0.0, 2.5), 30.0)
        return stage

    stage = base("bad_missing_asset.usda")
    cloud_volume(stage, "/World/Cloud", "./no_such_cloud.vdb")
    stage.GetRootLayer().Save()

    stage = base("bad_field_name.usda")
    vol = cloud_volume(stage, "/World/Cloud", CLOUD)
    UsdVol.OpenVDBAsset(stage.GetPrimAtPath("/World/Cloud/density")).CreateFieldNameAttr("smoke")
    stage.GetRootLayer().Save()

    # filePath authored as a string, not an asset.
    stage = base("bad_type.usda")
    # Authored through Sdf, which (unlike the Usd API) does not coerce a
    # value to its schema type.
    UsdVol.Volume.Define(stage, "/World/Cloud").CreateFieldRelationship("density", "/World/Cloud/density")
    stage.DefinePrim("/World/Cloud/density", "OpenVDBAsset")
    spec = stage.GetRootLayer().GetPrimAtPath("/World/Cloud/density")
    Sdf.AttributeSpec(spec, "filePath", Sdf.ValueTypeNames.String).default = CLOUD
    stage.GetRootLayer().Save()

    stage = base("bad_data_type.usda")
    cloud_volume(stage, "/World/Cloud", CLOUD)
    UsdVol.OpenVDBAsset(stage.GetPrimAtPath("/World/Cloud/density")).CreateFieldDataTypeAttr("float3")
    stage.GetRootLayer().Save()

    # The field relationship points at a light, not a field asset.
    stage = base("bad_field_target.usda")
    UsdLux.SphereLight.Define(stage, "/World/Bulb")
    UsdVol.Volume.Define(stage, "/World/Cloud").CreateFieldRelationship("density", "/World/Bulb")
    stage.GetRootLayer().Save()


def light_stages():
    """data/light_<kind>.usda: one light above a white ground plane seen
    straight down through a narrow camera, for the units check: the
    pixels are the plane's radiance E / pi under the light's irradiance E
    at the origin."""
    f = Sdf.ValueTypeNames.Float
    cases = {
        "distant_delta": lambda s: distant(s, angle=0.0, intensity=3.0, normalize=False),
        "distant_wide": lambda s: distant(s, angle=20.0, intensity=3.0, normalize=False),
        "distant_normalized": lambda s: distant(s, angle=20.0, intensity=3.0, normalize=True),
        "sphere": lambda s: sphere(s, normalize=False),
        "sphere_normalized": lambda s: sphere(s, normalize=True),
        "rect": lambda s: rect(s, normalize=False),
        "rect_normalized": lambda s: rect(s, normalize=True),
        "disk": lambda s: disk(s, normalize=False),
        "dome": lambda s: UsdLux.DomeLight.Define(s, "/World/Light").CreateIntensityAttr(0.7),
        "exposure_color": lambda s: exposure_color(s),
    }

    def distant(s, angle, intensity, normalize):
        l = UsdLux.DistantLight.Define(s, "/World/Light")
        l.CreateAngleAttr(angle)
        l.CreateIntensityAttr(intensity)
        l.CreateNormalizeAttr(normalize)
        l.AddRotateXOp().Set(-90.0)  # -Z (its shining) turned to -Y: straight down

    def sphere(s, normalize):
        l = UsdLux.SphereLight.Define(s, "/World/Light")
        l.CreateRadiusAttr(0.5)
        l.CreateIntensityAttr(2.0)
        l.CreateNormalizeAttr(normalize)
        l.AddTranslateOp().Set(Gf.Vec3d(0, 2, 0))

    def rect(s, normalize):
        l = UsdLux.RectLight.Define(s, "/World/Light")
        l.CreateWidthAttr(1.0)
        l.CreateHeightAttr(2.0)
        l.CreateIntensityAttr(2.0)
        l.CreateNormalizeAttr(normalize)
        l.AddTranslateOp().Set(Gf.Vec3d(0, 1.5, 0))
        l.AddRotateXOp().Set(-90.0)

    def disk(s, normalize):
        l = UsdLux.DiskLight.Define(s, "/World/Light")
        l.CreateRadiusAttr(0.75)
        l.CreateIntensityAttr(2.0)
        l.CreateNormalizeAttr(normalize)
        l.AddTranslateOp().Set(Gf.Vec3d(0, 1.5, 0))
        l.AddRotateXOp().Set(-90.0)

    def exposure_color(s):
        l = UsdLux.DistantLight.Define(s, "/World/Light")
        l.CreateAngleAttr(0.0)
        l.CreateIntensityAttr(0.5)
        l.CreateExposureAttr(2.0)
        l.CreateColorAttr(Gf.Vec3f(1.0, 0.5, 0.25))
        l.AddRotateXOp().Set(-90.0)

    for name, make in cases.items():
        stage = new_stage(os.path.join(DATA, "light_%s.usda" % name))
        ground = UsdGeom.Plane.Define(stage, "/World/Ground")
        ground.CreateAxisAttr("Y")
        ground.CreateWidthAttr(40.0)
        ground.CreateLengthAttr(40.0)
        ground.CreateDisplayColorAttr([Gf.Vec3f(1.0)])
        cam = camera(stage, "/World/Camera", (0.0, 0.0, 0.0), 0.5)
        cam.AddTranslateOp(opSuffix="lift").Set(Gf.Vec3d(0, 1, 0))
        cam.GetPrim().GetAttribute("xformOpOrder").Set(["xformOp:translate:lift", "xformOp:rotateX"])
        cam.GetPrim().CreateAttribute("xformOp:rotateX", f).Set(-90.0)
        make(stage)
        i = Sdf.ValueTypeNames.Int
        render_settings(
            stage, "/World/Camera", (8, 8), None,
            {"spp": (i, 256), "seed": (i, 3), "max_surface_bounces": (i, 1)},
        )
        stage.GetRootLayer().Save()


def zup_stage():
    """data/zup_shot.usda: a Z-up shot: the cloud lifted 1 along +Z (up),
    standing on a Mesh ground, beside a Cube and a Sphere, and a prim
    Nimbus does not render (a Cylinder)."""
    stage = new_stage(os.path.join(DATA, "zup_shot.usda"), up="Z")
    vol = cloud_volume(stage, "/World/Cloud", CLOUD, root_volume_material(stage))
    vol.AddTranslateOp().Set(Gf.Vec3d(0, 0, 1))
    ground = UsdGeom.Mesh.Define(stage, "/World/Ground")
    ground.CreatePointsAttr([(-3, -3, 0), (3, -3, 0), (3, 3, 0), (-3, 3, 0)])
    ground.CreateFaceVertexCountsAttr([4])
    ground.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
    ground.CreateDisplayColorAttr([Gf.Vec3f(0.4, 0.35, 0.3)])
    box = UsdGeom.Cube.Define(stage, "/World/Box")
    box.CreateSizeAttr(0.5)
    box.AddTranslateOp().Set(Gf.Vec3d(1.2, 0, 0.25))
    ball = UsdGeom.Sphere.Define(stage, "/World/Ball")
    ball.CreateRadiusAttr(0.3)
    ball.AddTranslateOp().Set(Gf.Vec3d(-1.2, 0, 0.3))
    UsdGeom.Cylinder.Define(stage, "/World/Post")
    cloud64_lights(stage)
    # Looking along +Y (the stage's horizontal), from 4 back and 1 up.
    cam = camera(stage, "/World/Camera", (0.0, -4.0, 1.0), 40.0)
    cam.AddRotateXOp().Set(90.0)
    i = Sdf.ValueTypeNames.Int
    render_settings(stage, "/World/Camera", (32, 24), None, {"spp": (i, 4), "seed": (i, 1)})
    stage.GetRootLayer().Save()


def main():
    os.makedirs(DATA, exist_ok=True)
    zup_stage()
    cloud64_example()
    sequence_stage()
    osl_stage()
    bad_stages()
    light_stages()
    print("wrote the stages", file=sys.stderr)


if __name__ == "__main__":
    main()
