//! The data model of a shader group: layers, instance values and
//! connections, built in code with the builder methods or read from text
//! by [`super::parse`]. A leaf: imports only spans and types.

use nimbus_lang_front::span::Span;
use nimbus_lang_front::types::BaseType;

/// A shader network: layers run in order, the last one is the root.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ShaderGroup {
    pub name: String,
    pub layers: Vec<Layer>,
    pub connections: Vec<Connection>,
    /// Where the group was declared (the whole file for a parsed group).
    pub span: Span,
}

/// One instance of a shader in a group.
#[derive(Clone, Debug, PartialEq)]
pub struct Layer {
    /// A library shader name (`"fbm_fog"`) or a path to a `.osl` file.
    pub shader: String,
    /// The layer's name, unique in the group.
    pub name: String,
    /// Instance values: they replace the parameters' defaults.
    pub values: Vec<InstanceValue>,
    /// The `shader` statement.
    pub span: Span,
}

/// `param TYPE NAME VALUES... ;`: a value for a parameter of the next layer.
#[derive(Clone, Debug, PartialEq)]
pub struct InstanceValue {
    pub param: String,
    /// The type the text form declared, checked against the parameter's
    /// type at link time; `None` for values built in code (the parameter's
    /// type is then taken as is).
    pub declared: Option<DeclaredType>,
    pub value: ParamValue,
    pub span: Span,
}

/// A type as written in a `param` statement.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct DeclaredType {
    pub base: BaseType,
    /// `None`: not an array; `Some(None)`: `[]`; `Some(Some(n))`: `[n]`.
    pub array: Option<Option<u32>>,
}

impl DeclaredType {
    /// The type's name as OSL writes it (`float[]`, `color`).
    pub fn name(self) -> String {
        match self.array {
            None => self.base.name().to_string(),
            Some(None) => format!("{}[]", self.base.name()),
            Some(Some(n)) => format!("{}[{n}]", self.base.name()),
        }
    }
}

/// The scalars of an instance value, flattened: one number per float of a
/// triple or matrix (row-major), one per array element and component.
/// Ints are accepted where floats are expected (as OSL converts them).
#[derive(Clone, Debug, PartialEq)]
pub enum ParamValue {
    Ints(Vec<i32>),
    Floats(Vec<f32>),
    Strings(Vec<String>),
}

impl ParamValue {
    /// Number of scalars.
    pub fn len(&self) -> usize {
        match self {
            ParamValue::Ints(v) => v.len(),
            ParamValue::Floats(v) => v.len(),
            ParamValue::Strings(v) => v.len(),
        }
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The values as floats (`None` for strings).
    pub fn as_floats(&self) -> Option<Vec<f32>> {
        match self {
            ParamValue::Ints(v) => Some(v.iter().map(|&i| i as f32).collect()),
            ParamValue::Floats(v) => Some(v.clone()),
            ParamValue::Strings(_) => None,
        }
    }
}

impl From<f32> for ParamValue {
    fn from(v: f32) -> Self {
        ParamValue::Floats(vec![v])
    }
}
impl From<i32> for ParamValue {
    fn from(v: i32) -> Self {
        ParamValue::Ints(vec![v])
    }
}
impl From<[f32; 3]> for ParamValue {
    fn from(v: [f32; 3]) -> Self {
        ParamValue::Floats(v.to_vec())
    }
}
impl From<Vec<f32>> for ParamValue {
    fn from(v: Vec<f32>) -> Self {
        ParamValue::Floats(v)
    }
}
impl From<&str> for ParamValue {
    fn from(v: &str) -> Self {
        ParamValue::Strings(vec![v.to_string()])
    }
}

/// `connect SRC_LAYER.SRC_PARAM DST_LAYER.DST_PARAM ;`: the destination
/// input takes the final value of the source output.
#[derive(Clone, Debug, PartialEq)]
pub struct Connection {
    pub src_layer: String,
    pub src_param: String,
    pub dst_layer: String,
    pub dst_param: String,
    pub span: Span,
}

impl ShaderGroup {
    /// An empty group.
    pub fn new(name: impl Into<String>) -> ShaderGroup {
        ShaderGroup { name: name.into(), ..ShaderGroup::default() }
    }

    /// Appends a layer running `shader`, named `name`, with no instance
    /// values yet.
    pub fn shader(mut self, shader: impl Into<String>, name: impl Into<String>) -> ShaderGroup {
        self.layers.push(Layer {
            shader: shader.into(),
            name: name.into(),
            values: Vec::new(),
            span: Span::DUMMY,
        });
        self
    }

    /// Sets an instance value on the most recently added layer. (The text
    /// form puts `param` before its `shader`; in code, the layer comes
    /// first.) Before any layer, the value goes to a placeholder layer with
    /// no shader, which [`link`] reports.
    pub fn param(mut self, param: impl Into<String>, value: impl Into<ParamValue>) -> ShaderGroup {
        if self.layers.is_empty() {
            self.layers.push(Layer {
                shader: String::new(),
                name: String::new(),
                values: Vec::new(),
                span: Span::DUMMY,
            });
        }
        if let Some(layer) = self.layers.last_mut() {
            layer.values.push(InstanceValue {
                param: param.into(),
                declared: None,
                value: value.into(),
                span: Span::DUMMY,
            });
        }
        self
    }

    /// Connects `src` (`"layer.output"`) to `dst` (`"layer.input"`). A name
    /// without a dot is taken as a layer with an empty parameter name, which
    /// [`link`] reports.
    pub fn connect(mut self, src: &str, dst: &str) -> ShaderGroup {
        let split = |s: &str| match s.split_once('.') {
            Some((l, p)) => (l.to_string(), p.to_string()),
            None => (s.to_string(), String::new()),
        };
        let (src_layer, src_param) = split(src);
        let (dst_layer, dst_param) = split(dst);
        self.connections.push(Connection { src_layer, src_param, dst_layer, dst_param, span: Span::DUMMY });
        self
    }

    /// The index of the layer named `name`.
    pub fn layer_index(&self, name: &str) -> Option<usize> {
        self.layers.iter().position(|l| l.name == name)
    }

    /// The root (last) layer.
    pub fn root(&self) -> Option<&Layer> {
        self.layers.last()
    }
}
