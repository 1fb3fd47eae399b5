//! The renderer state a shader reads: OSL's `ShaderGlobals` for volumes.
//!
//! This `#[repr(C)]` struct is part of the shader ABI: the reference
//! interpreter reads [`crate::ir::Global`] values from it, and the JIT's
//! generated code reads the same fields at the same offsets. Fields are
//! declared in the order of [`crate::ir::Global::ALL`] (without `Ci`, which
//! the shader writes to its closure output instead).
//!
//! Conventions:
//! - All positions and directions are in "common" space, which Nimbus
//!   defines to be world space.
//! - `N` and `Ng` are zero for volume samples (there is no surface).
//! - `dPdu`, `dPdv` are zero (a volume has no surface parameters).
//!   `dPdx`, `dPdy`, `dPdz` are the ray differentials: the change of P per
//!   pixel step right and up on the image and per footprint step along the
//!   ray (the renderer's footprint function fills them; zero means no
//!   derivatives, and every `Dx` is then 0).
//! - `raytype` holds the calling ray's type bits
//!   ([`crate::builtins::RAY_TYPES`]); 0 outside a render.

/// The globals of one shader evaluation (see the module docs).
#[allow(non_snake_case)]
#[repr(C)]
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ShaderGlobals {
    /// Sample position (point).
    pub P: [f32; 3],
    /// Incident ray direction (vector), pointing towards the sample.
    pub I: [f32; 3],
    /// Shading normal (zero in volumes).
    pub N: [f32; 3],
    /// Geometric normal (zero in volumes).
    pub Ng: [f32; 3],
    /// Surface parameters (zero in volumes).
    pub u: f32,
    pub v: f32,
    /// Derivatives of P with respect to u and v (zero in volumes).
    pub dPdu: [f32; 3],
    pub dPdv: [f32; 3],
    /// Shutter time of the sample.
    pub time: f32,
    /// Shutter length.
    pub dtime: f32,
    /// Motion of P per unit time (vector).
    pub dPdtime: [f32; 3],
    /// Ray origin of the sample (point).
    pub Ps: [f32; 3],
    /// Ray differentials of P (see the module docs).
    pub dPdx: [f32; 3],
    pub dPdy: [f32; 3],
    pub dPdz: [f32; 3],
    /// The calling ray's type bits.
    pub raytype: i32,
}

impl Default for ShaderGlobals {
    /// Everything zero, except `I`, which points down -Z (a camera ray in
    /// camera space looks down -Z), so that shaders that normalize `I` get a
    /// unit vector.
    fn default() -> Self {
        ShaderGlobals {
            P: [0.0; 3],
            I: [0.0, 0.0, -1.0],
            N: [0.0; 3],
            Ng: [0.0; 3],
            u: 0.0,
            v: 0.0,
            dPdu: [0.0; 3],
            dPdv: [0.0; 3],
            time: 0.0,
            dtime: 0.0,
            dPdtime: [0.0; 3],
            Ps: [0.0; 3],
            dPdx: [0.0; 3],
            dPdy: [0.0; 3],
            dPdz: [0.0; 3],
            raytype: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_is_the_documented_abi() {
        // 11 triples, 4 floats and an int, no padding.
        assert_eq!(std::mem::size_of::<ShaderGlobals>(), (11 * 3 + 5) * 4);
        assert_eq!(std::mem::offset_of!(ShaderGlobals, raytype), 148);
        assert_eq!(std::mem::offset_of!(ShaderGlobals, u), 48);
        assert_eq!(std::mem::offset_of!(ShaderGlobals, time), 80);
        assert_eq!(std::mem::offset_of!(ShaderGlobals, Ps), 100);
    }
}
