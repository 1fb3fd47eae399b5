//! The shipped simulations: a fire, a smoke plume, an explosion and an ash
//! cloud, each a [`Preset`] of domain, emitters and constants.
//!
//! Units: metres and seconds (24 frames per second); velocities in metres
//! per second; `temperature` is normalized heat above ambient (0 ambient,
//! about 1 in a flame; the pyro shaders map it to kelvin), `density` is
//! smoke per unit of the shader's extinction, `fuel` and `flame` are in
//! [0, 1] (flame: the burn intensity).

use crate::forces::{Combustion, Decay, Turbulence};

/// Where an emitter injects.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Shape {
    Sphere { center: [f32; 3], radius: f32 },
}

/// An emitter: what it sets inside its shape over its time window.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Emitter {
    pub shape: Shape,
    /// Seconds `[start, end)` during which it emits.
    pub window: [f32; 2],
    pub fuel: f32,
    pub temperature: f32,
    pub density: f32,
    /// Injected velocity (m/s).
    pub velocity: [f32; 3],
    /// Outward speed from the shape's centre (m/s): a blast.
    pub radial_speed: f32,
    /// Noise modulating the emission: spatial frequency (1/m), how fast it
    /// evolves (1/s), and how much of the emission it takes away (0..1).
    pub noise_frequency: f32,
    pub noise_speed: f32,
    pub noise_amount: f32,
}

/// A simulation: domain, emitters and constants.
#[derive(Clone, Debug, PartialEq)]
pub struct Preset {
    pub name: &'static str,
    pub description: &'static str,
    /// World box of the domain (m); the floor is `min.y`.
    pub min: [f32; 3],
    pub max: [f32; 3],
    /// Default cells across x (the other axes follow the box's aspect,
    /// rounded up to multiples of 16).
    pub res: usize,
    pub fps: f32,
    pub substeps: u32,
    /// Frames simulated before frame 1 (not written), so the shot starts
    /// with the effect established.
    pub preroll: u32,
    pub frames: u32,
    pub emitters: Vec<Emitter>,
    pub combustion: Combustion,
    pub decay: Decay,
    /// Buoyancy: upward acceleration per unit temperature, downward per
    /// unit density (m/s^2).
    pub buoyancy: [f32; 2],
    pub vorticity: f32,
    pub turbulence: Turbulence,
    pub wind: [f32; 3],
    /// Rate (1/s) at which the air relaxes to `wind` (0: no wind).
    pub wind_rate: f32,
}

const NO_BURN: Combustion =
    Combustion { ignition: 1e9, burn_rate: 0.0, heat: 0.0, soot: 0.0, expansion: 0.0 };

/// Every preset, by name.
pub fn all() -> Vec<Preset> {
    vec![fire(), smoke(), explosion(), ash()]
}

/// The preset called `name`.
pub fn by_name(name: &str) -> Option<Preset> {
    all().into_iter().find(|p| p.name == name)
}

/// A gas fire: a burner feeding fuel that ignites, licks up as flames and
/// turns to a thin dark smoke column.
pub fn fire() -> Preset {
    Preset {
        name: "fire",
        description: "a burner's flames rising into a smoke column (2 x 3 x 2 m)",
        min: [-1.0, 0.0, -1.0],
        max: [1.0, 3.0, 1.0],
        res: 128,
        fps: 24.0,
        substeps: 2,
        preroll: 12,
        frames: 48,
        emitters: vec![Emitter {
            shape: Shape::Sphere { center: [0.0, 0.05, 0.0], radius: 0.32 },
            window: [0.0, 1e9],
            fuel: 1.0,
            temperature: 0.6,
            density: 0.0,
            velocity: [0.0, 1.2, 0.0],
            radial_speed: 0.0,
            noise_frequency: 4.0,
            noise_speed: 2.5,
            noise_amount: 0.8,
        }],
        combustion: Combustion { ignition: 0.3, burn_rate: 5.0, heat: 1.2, soot: 0.35, expansion: 0.6 },
        decay: Decay { cooling: 1.6, dissipation: 0.15, fuel: 0.5 },
        buoyancy: [4.0, 0.4],
        vorticity: 0.6,
        turbulence: Turbulence { amplitude: 30.0, frequency: 3.5, speed: 3.0 },
        wind: [0.0; 3],
        wind_rate: 0.0,
    }
}

/// A smoke plume: warm smoke from a vent, rolling and spreading.
pub fn smoke() -> Preset {
    Preset {
        name: "smoke",
        description: "a warm smoke plume from a ground vent (2.4 x 3.6 x 2.4 m)",
        min: [-1.2, 0.0, -1.2],
        max: [1.2, 3.6, 1.2],
        res: 128,
        fps: 24.0,
        substeps: 1,
        preroll: 24,
        frames: 48,
        emitters: vec![Emitter {
            shape: Shape::Sphere { center: [0.0, 0.12, 0.0], radius: 0.36 },
            window: [0.0, 1e9],
            fuel: 0.0,
            temperature: 0.8,
            density: 1.0,
            velocity: [0.0, 1.0, 0.0],
            radial_speed: 0.0,
            noise_frequency: 2.5,
            noise_speed: 1.5,
            noise_amount: 0.75,
        }],
        combustion: NO_BURN,
        decay: Decay { cooling: 0.4, dissipation: 0.02, fuel: 0.0 },
        buoyancy: [2.5, 0.15],
        vorticity: 0.9,
        turbulence: Turbulence { amplitude: 16.0, frequency: 2.2, speed: 1.2 },
        wind: [0.0; 3],
        wind_rate: 0.0,
    }
}

/// An explosion: a fuel burst that detonates, blooms into a fireball and
/// rises as a mushroom of dark smoke.
pub fn explosion() -> Preset {
    Preset {
        name: "explosion",
        description: "a ground fuel burst blooming into a rising fireball (4 x 4 x 4 m)",
        min: [-2.0, 0.0, -2.0],
        max: [2.0, 4.0, 2.0],
        res: 128,
        fps: 24.0,
        substeps: 2,
        preroll: 0,
        frames: 48,
        emitters: vec![Emitter {
            shape: Shape::Sphere { center: [0.0, 0.35, 0.0], radius: 0.45 },
            window: [0.0, 0.2],
            fuel: 1.5,
            temperature: 1.0,
            density: 0.3,
            velocity: [0.0, 3.0, 0.0],
            radial_speed: 5.0,
            noise_frequency: 3.0,
            noise_speed: 3.0,
            noise_amount: 0.7,
        }],
        combustion: Combustion { ignition: 0.3, burn_rate: 6.0, heat: 1.0, soot: 0.9, expansion: 2.5 },
        decay: Decay { cooling: 0.9, dissipation: 0.03, fuel: 0.3 },
        buoyancy: [3.0, 0.25],
        vorticity: 0.6,
        turbulence: Turbulence { amplitude: 12.0, frequency: 1.5, speed: 2.0 },
        wind: [0.0; 3],
        wind_rate: 0.0,
    }
}

/// An ash cloud: a dense eruption column bent downwind into a spreading
/// plume.
pub fn ash() -> Preset {
    Preset {
        name: "ash",
        description: "an eruption column bent downwind into an ash plume (10 x 6 x 5 m)",
        min: [-5.0, 0.0, -2.5],
        max: [5.0, 6.0, 2.5],
        res: 160,
        fps: 24.0,
        substeps: 1,
        preroll: 48,
        frames: 48,
        emitters: vec![Emitter {
            shape: Shape::Sphere { center: [-3.2, 0.2, 0.0], radius: 0.55 },
            window: [0.0, 1e9],
            fuel: 0.0,
            temperature: 1.0,
            density: 1.5,
            velocity: [0.0, 4.0, 0.0],
            radial_speed: 0.0,
            noise_frequency: 1.6,
            noise_speed: 1.2,
            noise_amount: 0.7,
        }],
        combustion: NO_BURN,
        decay: Decay { cooling: 0.35, dissipation: 0.01, fuel: 0.0 },
        buoyancy: [2.2, 0.2],
        vorticity: 0.7,
        turbulence: Turbulence { amplitude: 5.0, frequency: 0.8, speed: 0.8 },
        wind: [2.0, 0.0, 0.0],
        wind_rate: 0.35,
    }
}
