//! Shader groups: a network of shader layers, their instance values and
//! the connections between them, and the linker that turns a group into
//! ONE shader function (see `docs/architecture.md`).
//!
//! - [`ShaderGroup`] is the data model, built in code with the builder
//!   methods ([`ShaderGroup::param`], [`ShaderGroup::shader`],
//!   [`ShaderGroup::connect`]) or read from the text form by [`parse`]
//!   (files ending in `.group`, like OSL's serialized groups).
//! - [`link`] checks the group against the layers' checked shaders and
//!   inlines the layers, in order, into one [`nimbus_lang_front::ir::Module`]; see
//!   [`link`]'s module docs for the invariants of the result.
//! - [`resolve`] is the default way to find a layer's shader: a name from
//!   the shader library (`fbm_fog`) or a path to a `.osl` file.
//!
//! Invariants of a group (checked by [`parse`] for text, and again by
//! [`link`] for groups built in code):
//! - layer names are unique; the LAST layer is the root;
//! - a connection's source layer comes strictly before its destination
//!   layer (OSL requires upstream layers first), so the network is acyclic
//!   and running the layers in order evaluates every source before use;
//! - a destination parameter has at most one connection and one instance
//!   value per layer.

mod model;
pub mod parse;
mod plan;
mod reads;
mod copy;
pub mod link;
pub mod resolve;

pub use link::{FieldInput, GroupOutput, LinkOptions, LinkedGroup, ShaderRequest, link};
pub use model::*;
pub use parse::parse;
pub use resolve::LibraryResolver;
