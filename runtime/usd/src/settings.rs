//! Render settings: a `UsdRenderSettings` prim's `resolution`, `camera`
//! and products (a `RenderProduct`'s `productName` ending in `.png` is the
//! PNG output, any other the EXR), and its `nimbus:<key>` attributes,
//! which are `[render]` keys (`int nimbus:spp = 64`,
//! `token nimbus:quality = "production"`); then the sidecar
//! `<stage>.nimbus.toml` beside the stage, whose `[render]` and `[output]`
//! tables override the stage's. The command line overrides both.

use std::path::Path;

use nimbus_runtime::scene_file::SceneError;
use openusd::sdf::Value as V;
use openusd::usd::Prim;
use toml::{Table, Value};

use crate::document::{Document, text, toml_value};
use crate::read::{Reader, targets, type_name};

/// The `RenderSettings` prim to use: the stage's
/// `renderSettingsPrimPath` metadata, else the first one found.
pub(crate) fn settings_prim(r: &Reader, all: &[Prim]) -> Option<Prim> {
    if let Ok(Some(V::String(p))) = r.stage.stage_metadata("renderSettingsPrimPath")
        && let Some(found) = all.iter().find(|s| s.path().as_str() == p)
    {
        return Some(found.clone());
    }
    all.first().cloned()
}

/// Applies the settings prim to the document; returns its camera, if it
/// names one.
pub(crate) fn apply(r: &Reader, prim: &Prim, doc: &mut Document) -> Result<Option<Prim>, SceneError> {
    if let Some(V::Vec2i(res)) = r.value(prim, "resolution")? {
        doc.render.insert("resolution".into(), Value::Array(vec![res.x.into(), res.y.into()]));
    }
    for name in prim.property_names().unwrap_or_default() {
        let Some(key) = name.as_str().strip_prefix("nimbus:") else { continue };
        if let Some(v) = toml_value(r, prim, name.as_str(), "a [render] setting")? {
            doc.render.insert(key.to_string(), v);
        }
    }
    for product in targets(r, prim, "products")? {
        let p = r.stage.prim(product.clone());
        if type_name(&p) != "RenderProduct" {
            continue;
        }
        let Some(name) = r.token(&p, "productName")? else { continue };
        let is_png = Path::new(&name).extension().is_some_and(|e| e.eq_ignore_ascii_case("png"));
        doc.output.insert(if is_png { "png" } else { "exr" }.into(), text(name));
        if !targets(r, &p, "orderedVars")?.is_empty() {
            r.warn(&product, "its RenderVars are not read; Nimbus writes its own AOVs to the EXR");
        }
    }
    Ok(targets(r, prim, "camera")?.first().map(|c| r.stage.prim(c.clone())))
}

/// The sidecar `<stage stem>.nimbus.toml`, when there is one: its
/// `[render]` and `[output]` keys replace the stage's.
pub(crate) fn sidecar(stage: &Path, doc: &mut Document) -> Result<(), SceneError> {
    let Some(stem) = stage.file_stem() else { return Ok(()) };
    let file = stage.with_file_name(format!("{}.nimbus.toml", stem.to_string_lossy()));
    if !file.is_file() {
        return Ok(());
    }
    let err = |message: String| SceneError { file: file.clone(), line: None, key: None, message };
    let text = std::fs::read_to_string(&file).map_err(|e| err(format!("cannot read the sidecar: {e}")))?;
    let table: Table = toml::from_str(&text).map_err(|e| err(e.to_string()))?;
    for (name, v) in table {
        let target = match name.as_str() {
            "render" => &mut doc.render,
            "output" => &mut doc.output,
            other => {
                return Err(err(format!(
                    "a sidecar holds [render] and [output] only; `{other}` belongs in the stage"
                )));
            }
        };
        let Value::Table(t) = v else { return Err(err(format!("`{name}` must be a table"))) };
        target.extend(t);
    }
    Ok(())
}
