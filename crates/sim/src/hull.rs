//! The envelope's geometry and what follows from it: volume, lift, mass,
//! added mass and drag area.
//!
//! The envelope is a prolate ellipsoid of length `L` and diameter `D`:
//!
//! * volume `V = (pi / 6) L D^2`;
//! * gross lift `(rho_air - rho_He) V g` (Archimedes, with the helium's weight);
//! * structural mass (envelope, gondola, ballast) follows from the trim:
//!   `m_s = gross lift / g - trim / g`;
//! * the moving mass includes the helium, `m = m_s + rho_He V`;
//! * added mass for motion across the long axis is `k2 rho_air V`, with Lamb's
//!   coefficient `k2` from the closed form for a prolate spheroid (Lamb,
//!   Hydrodynamics, 6th ed., 1932, sec. 373): with eccentricity
//!   `e = sqrt(1 - (D/L)^2)`,
//!   `beta0 = 1/e^2 - (1 - e^2)/(2 e^3) ln((1 + e)/(1 - e))` and `k2 = beta0 / (2 - beta0)`.
//!   For `L/D = 3` this gives `k2 = 0.80`; for a neutrally buoyant hull the
//!   effective vertical inertia is then ~1.8x its own mass. Without it the
//!   simulated blimp reacts far faster than a real one;
//! * the drag area is the projection seen from above, `A = (pi / 4) L D`.

use std::f64::consts::PI;

use crate::config::{HullConfig, GRAVITY_MPS2};

/// Lamb's added-mass coefficient `k2` for transverse motion of a prolate
/// spheroid with the given length-to-diameter ratio (>= 1; 1 is a sphere, 0.5).
pub fn lamb_transverse_coefficient(fineness_ratio: f64) -> f64 {
    let e2 = 1.0 - 1.0 / (fineness_ratio * fineness_ratio);
    if e2 < 1e-6 {
        // Series limit at the sphere: k2 -> 1/2 as e -> 0.
        return 0.5;
    }
    let e = e2.sqrt();
    let beta0 = 1.0 / e2 - (1.0 - e2) / (2.0 * e2 * e) * ((1.0 + e) / (1.0 - e)).ln();
    beta0 / (2.0 - beta0)
}

/// Derived quantities of the hull, computed once from its configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hull {
    /// Envelope volume, m^3.
    pub volume_m3: f64,
    /// Gross lift of the helium, newtons.
    pub gross_lift_n: f64,
    /// Mass that moves with the hull (structure plus helium), kg.
    pub moving_mass_kg: f64,
    /// Added mass of the air moved with the hull, kg.
    pub added_mass_kg: f64,
    /// Planform area seen from above, m^2.
    pub drag_area_m2: f64,
    /// Quadratic drag factor `0.5 rho C_d A`, N s^2/m^2.
    pub quadratic_drag_n_s2_per_m2: f64,
    /// Height from the range sensor to the envelope's top, metres.
    pub height_m: f64,
    trim_net_lift_n: f64,
}

impl Hull {
    /// Derive the hull from its configuration (which [`crate::SimConfig::validate`] has checked).
    pub fn new(config: &HullConfig) -> Hull {
        let volume_m3 = config.volume_m3();
        let gross_lift_n = config.gross_lift_n();
        let structural_mass_kg = config.structural_mass_kg();
        let moving_mass_kg = structural_mass_kg + config.helium_density_kg_m3 * volume_m3;
        let k2 = lamb_transverse_coefficient(config.length_m / config.diameter_m);
        let added_mass_kg = k2 * config.air_density_kg_m3 * volume_m3;
        let drag_area_m2 = PI / 4.0 * config.length_m * config.diameter_m;
        Hull {
            volume_m3,
            gross_lift_n,
            moving_mass_kg,
            added_mass_kg,
            drag_area_m2,
            quadratic_drag_n_s2_per_m2: 0.5
                * config.air_density_kg_m3
                * config.drag_coefficient
                * drag_area_m2,
            height_m: config.diameter_m + config.gondola_drop_m,
            trim_net_lift_n: config.trim_net_lift_n,
        }
    }

    /// Mass of envelope, gondola and ballast (everything but the helium), kg.
    pub fn structural_mass_kg(&self) -> f64 {
        (self.gross_lift_n - self.trim_net_lift_n) / GRAVITY_MPS2
    }

    /// Inertia for vertical acceleration, `m + m_added`, kg.
    pub fn effective_mass_kg(&self) -> f64 {
        self.moving_mass_kg + self.added_mass_kg
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn lamb_coefficient_matches_tabulated_values() {
        // Lamb (1932), table in sec. 373; also Munk (1924): k2 for L/D = 1, 2, 4, 10 is 0.5, 0.702, 0.860, 0.960.
        assert_relative_eq!(lamb_transverse_coefficient(1.0), 0.5, epsilon = 1e-6);
        assert_relative_eq!(lamb_transverse_coefficient(2.0), 0.702, epsilon = 3e-3);
        assert_relative_eq!(lamb_transverse_coefficient(4.0), 0.860, epsilon = 2e-3);
        assert_relative_eq!(lamb_transverse_coefficient(10.0), 0.960, epsilon = 2e-3);
        // Approaches the sphere continuously.
        assert_relative_eq!(lamb_transverse_coefficient(1.001), 0.5, epsilon = 1e-3);
    }

    #[test]
    fn default_hull_is_a_plausible_indoor_blimp() {
        let hull = Hull::new(&HullConfig::default());
        assert_relative_eq!(hull.volume_m3, 0.3393, epsilon = 1e-3);
        // Gross lift ~0.35 kg: room for the paper's 200 g gondola plus envelope.
        assert!((0.3..0.4).contains(&(hull.gross_lift_n / GRAVITY_MPS2)));
        let ratio = hull.effective_mass_kg() / hull.moving_mass_kg;
        assert!((1.7..1.85).contains(&ratio), "inertia ratio {ratio}");
    }
}
