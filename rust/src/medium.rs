//! The linear medium of a flexible boundary and where its contacts are, in
//! scaled units, with the one set of checks on them: the scene (in its own
//! units), the compiler, the modal boundaries (`boundary`) and the
//! contact-response kernels (`response`) all ask these, so a scene that
//! one representation accepts the other does not refuse for its geometry.

/// A linear medium in scaled units; densities are per area (membrane,
/// plate: rho h) or per length (string).
#[derive(Debug, Clone, PartialEq)]
pub enum Medium {
    Membrane {
        tension: f64,
        density: f64,
        foundation: f64,
    },
    Plate {
        bending: f64,
        density: f64,
        foundation: f64,
    },
    String {
        tension: f64,
        density: f64,
        foundation: f64,
    },
}

/// Where the contacts are. `size` None: unbounded; Some([Lx, Ly]) a
/// rectangle [0, Lx] x [0, Ly] (membrane, plate), Some([L]) a segment
/// [0, L] (string), edges fixed (simply supported for the plate).
#[derive(Debug, Clone, PartialEq)]
pub struct Geometry {
    pub size: Option<Vec<f64>>,
    pub contacts: Vec<Vec<f64>>,
    /// Disk radius (membrane, plate) or segment half-width (string); 0 is a
    /// point load, allowed on the string only.
    pub patch_radius: f64,
}

/// The input of a medium a refusal is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    /// Tension (membrane, string) or bending stiffness (plate).
    Stiffness,
    Density,
    Foundation,
}

/// Why a medium cannot be used.
#[derive(Debug, Clone, PartialEq)]
pub struct MediumError {
    pub part: Part,
    pub message: String,
}

impl Medium {
    /// Mass per unit area (string: per unit length).
    pub fn density(&self) -> f64 {
        match *self {
            Medium::Membrane { density, .. }
            | Medium::Plate { density, .. }
            | Medium::String { density, .. } => density,
        }
    }

    /// Driving-point mobility (velocity per force) of the unbounded medium
    /// without foundation, where a point force has one: 1/(8 sqrt(D rho h))
    /// on a plate, 1/(2 sqrt(T rho)) on a string, both independent of
    /// frequency; under a point force a membrane's displacement diverges.
    pub fn point_mobility(&self) -> Option<f64> {
        match *self {
            Medium::Membrane { .. } => None,
            Medium::Plate {
                bending, density, ..
            } => Some(1.0 / (8.0 * (bending * density).sqrt())),
            Medium::String {
                tension, density, ..
            } => Some(1.0 / (2.0 * (tension * density).sqrt())),
        }
    }

    pub fn dims(&self) -> usize {
        match self {
            Medium::String { .. } => 1,
            _ => 2,
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            Medium::Membrane { .. } => "membrane",
            Medium::Plate { .. } => "plate",
            Medium::String { .. } => "string",
        }
    }

    /// (stiffness, density, foundation): tension or bending stiffness, and
    /// the densities and foundation as given.
    pub fn parts(&self) -> (f64, f64, f64) {
        match *self {
            Medium::Membrane {
                tension,
                density,
                foundation,
            }
            | Medium::String {
                tension,
                density,
                foundation,
            } => (tension, density, foundation),
            Medium::Plate {
                bending,
                density,
                foundation,
            } => (bending, density, foundation),
        }
    }

    /// The medium's inputs, and the ratios its responses are built from:
    /// stiffness and density finite and > 0, foundation finite and >= 0,
    /// and the wave speed (membrane, string) or bending ratio (plate) and
    /// the foundation frequency, each a ratio to the density, representable.
    pub fn check(&self) -> Result<(), MediumError> {
        let (stiffness, density, foundation) = self.parts();
        let what = match self {
            Medium::Plate { .. } => "bending stiffness",
            _ => "tension",
        };
        let refuse = |part: Part, message: String| Err(MediumError { part, message });
        if !(stiffness.is_finite() && stiffness > 0.0) {
            return refuse(
                Part::Stiffness,
                format!("{what} must be finite and > 0 (got {stiffness})"),
            );
        }
        if !(density.is_finite() && density > 0.0) {
            return refuse(
                Part::Density,
                format!("density must be finite and > 0 (got {density})"),
            );
        }
        if !(foundation.is_finite() && foundation >= 0.0) {
            return refuse(
                Part::Foundation,
                format!("foundation must be finite and >= 0 (got {foundation})"),
            );
        }
        let ok = |x: f64| x.is_finite() && x < 1e200;
        if !ok(foundation / density) {
            return refuse(
                Part::Foundation,
                "makes the boundary's foundation frequency overflow: its ratio to boundary.density is too large".into(),
            );
        }
        let stiff = stiffness / density;
        if !(ok(stiff) && stiff > 1e-200) {
            return refuse(
                Part::Stiffness,
                "its ratio to boundary.density is out of the representable range".into(),
            );
        }
        Ok(())
    }
}

/// Whether a contact at `x` with a patch of radius (half-width) `a` lies
/// inside [0, l]: a patch may touch an edge (its averaging stays exact, and
/// the closed-form responses take an image that touches it); a point
/// (a = 0) must lie strictly inside (every mode vanishes on the edge).
pub fn inside(x: f64, l: f64, a: f64) -> bool {
    x.is_finite() && x > 0.0 && x < l && x - a >= 0.0 && x + a <= l
}

/// The first contact, and its coordinate, whose patch of radius `a` does
/// not lie inside the box of edges `size` (`inside`).
pub fn first_outside(contacts: &[Vec<f64>], size: &[f64], a: f64) -> Option<(usize, usize)> {
    contacts.iter().enumerate().find_map(|(i, p)| {
        p.iter()
            .zip(size)
            .position(|(&x, &l)| !inside(x, l, a))
            .map(|d| (i, d))
    })
}

/// The first contact whose disk (radius `a`) overlaps that of an earlier
/// one: (earlier, later, centre distance). Two disks may touch.
pub fn first_overlap(contacts: &[Vec<f64>], a: f64) -> Option<(usize, usize, f64)> {
    for i in 0..contacts.len() {
        for j in 0..i {
            let d: f64 = contacts[i]
                .iter()
                .zip(&contacts[j])
                .map(|(x, y)| (x - y) * (x - y))
                .sum::<f64>()
                .sqrt();
            if d < 2.0 * a {
                return Some((j, i, d));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_patch_may_touch_an_edge_and_a_point_may_not() {
        assert!(inside(2.0, 200.0, 2.0));
        assert!(inside(198.0, 200.0, 2.0));
        assert!(!inside(1.9, 200.0, 2.0));
        assert!(!inside(0.0, 200.0, 0.0));
        assert!(!inside(200.0, 200.0, 0.0));
        assert!(!inside(f64::NAN, 200.0, 0.0));
        assert_eq!(
            first_outside(
                &[vec![100.0, 100.0], vec![100.0, 199.0]],
                &[200.0, 200.0],
                2.0
            ),
            Some((1, 1))
        );
        assert_eq!(
            first_overlap(&[vec![0.0, 0.0], vec![4.0, 0.0], vec![5.0, 0.0]], 2.0),
            Some((1, 2, 1.0))
        );
    }

    #[test]
    fn medium_checks_name_the_part() {
        let m = |tension: f64, density: f64, foundation: f64| Medium::Membrane {
            tension,
            density,
            foundation,
        };
        assert!(m(0.1, 0.1, 0.001).check().is_ok());
        assert_eq!(m(0.0, 0.1, 0.0).check().unwrap_err().part, Part::Stiffness);
        assert_eq!(m(0.1, -1.0, 0.0).check().unwrap_err().part, Part::Density);
        assert_eq!(
            m(0.1, 1.0, -1.0).check().unwrap_err().part,
            Part::Foundation
        );
        assert_eq!(
            m(1e300, 1e-300, 0.0).check().unwrap_err().part,
            Part::Stiffness
        );
        assert_eq!(
            m(1.0, 1e-300, 1e100).check().unwrap_err().part,
            Part::Foundation
        );
    }
}
