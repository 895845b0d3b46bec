//! SI <-> scaled units (docs/model.md, Units).
//!
//! The engine always integrates in scaled units, where the first impact's
//! overlap, time and energy are O(1); an SI scene is converted on the way in
//! and its tables are converted back on the way out.

/// SI value of one scaled unit of each base quantity (all 1 for scaled scenes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UnitScale {
    pub mass: f64,
    pub length: f64,
    pub time: f64,
}

impl UnitScale {
    pub const IDENTITY: UnitScale = UnitScale {
        mass: 1.0,
        length: 1.0,
        time: 1.0,
    };

    /// delta* = (m_ref V0^2 / k_ref)^(2/5), tau* = delta* / V0.
    pub fn from_reference(m_ref: f64, k_ref: f64, v0: f64) -> UnitScale {
        let length = (m_ref * v0 * v0 / k_ref).powf(0.4);
        UnitScale {
            mass: m_ref,
            length,
            time: length / v0,
        }
    }

    pub fn velocity(&self) -> f64 {
        self.length / self.time
    }
    pub fn force(&self) -> f64 {
        self.mass * self.length / (self.time * self.time)
    }
    pub fn energy(&self) -> f64 {
        self.force() * self.length
    }
    pub fn power(&self) -> f64 {
        self.energy() / self.time
    }
    /// Hertz constant, N / m^(3/2).
    pub fn hertz(&self) -> f64 {
        self.force() / self.length.powf(1.5)
    }
    /// Areal density kg/m^2 (membrane, plate rho*h).
    pub fn areal_density(&self) -> f64 {
        self.mass / (self.length * self.length)
    }
    pub fn line_density(&self) -> f64 {
        self.mass / self.length
    }
    /// Membrane tension N/m.
    pub fn line_tension(&self) -> f64 {
        self.force() / self.length
    }
    /// Winkler stiffness of a membrane/plate, N/m^3.
    pub fn areal_foundation(&self) -> f64 {
        self.force() / self.length.powi(3)
    }
    /// Winkler stiffness of a string, N/m^2.
    pub fn line_foundation(&self) -> f64 {
        self.force() / self.length.powi(2)
    }
    /// Plate bending stiffness N m.
    pub fn bending(&self) -> f64 {
        self.force() * self.length
    }
    pub fn frequency(&self) -> f64 {
        1.0 / self.time
    }
}

/// A scaled quantity as the scene's messages give it: in an SI scene
/// times `factor` (its SI unit per scaled one), with `unit`; in a scaled
/// scene as it is.
pub fn shown(x: f64, factor: f64, unit: &str, units: crate::scene::Units) -> String {
    match units {
        crate::scene::Units::Si => format!("{:.4e} {unit}", x * factor),
        crate::scene::Units::Scaled => format!("{x:.4e}"),
    }
}
