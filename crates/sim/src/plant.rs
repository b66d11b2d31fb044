//! The vertical dynamics of the blimp: forces, integration, floor and ceiling.
//!
//! With height `h` of the range sensor above the floor (metres), vertical
//! velocity `v` (m/s, up positive) and normalised rotor speed `w`:
//!
//! ```text
//! (m + m_added) dv/dt = B_net(t) + T(w) - D(v) + F_gust(t)
//! dh/dt = v
//! dw/dt = (w_cmd(u) - w) / tau
//! D(v)  = 0.5 rho C_d A |v| v + c_lin v
//! ```
//!
//! `B_net` is the net static lift (see [`crate::disturbance::net_lift_n`]), `T`
//! the motors' thrust ([`crate::motor`]), `D` the drag and `F_gust` the gust
//! force, both held constant across one integration step. The state is
//! advanced by classic fourth-order Runge-Kutta with a fixed step.
//!
//! Floor (`h = 0`) and ceiling (`h = ceiling - hull height`) are physical and
//! the contact is inelastic: the velocity into the surface is removed at
//! impact, and a blimp pressed against a surface stays there (the normal force
//! cancels the net force) until the net force pulls it away.

use crate::hull::Hull;
use crate::motor::Motors;

/// How high a blimp must first rise before touching the floor again counts as
/// a collision, metres. Resting on the floor after switch-on is not a
/// collision; a hop of a few centimetres while the motors spin up is not a
/// flight either.
pub const LIFT_OFF_HEIGHT_M: f64 = 0.05;

/// Which surface the hull touches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Surface {
    /// The floor under the sensor.
    Floor,
    /// The ceiling above the envelope.
    Ceiling,
}

/// One contact of the hull with floor or ceiling after lift-off.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Collision {
    /// When the contact began, seconds since reset.
    pub t_s: f64,
    /// Which surface was hit.
    pub surface: Surface,
    /// Speed towards the surface at impact, m/s.
    pub impact_speed_mps: f64,
}

/// The continuous state of the plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantState {
    /// Sensor height above the floor, metres.
    pub height_m: f64,
    /// Vertical velocity, m/s.
    pub velocity_mps: f64,
    /// Normalised rotor speed, in `[-1, 1]`.
    pub rotor_speed: f64,
}

/// The forces and geometry that do not change during a flight.
#[derive(Debug, Clone)]
pub struct Plant {
    hull: Hull,
    motors: Motors,
    linear_damping_n_s_per_m: f64,
    max_height_m: f64,
}

/// Forces that are held constant across one integration step, newtons.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExternalForces {
    /// Net static lift.
    pub net_lift_n: f64,
    /// Gust force.
    pub gust_n: f64,
}

impl Plant {
    /// The plant a simulator configuration describes: its hull, motors,
    /// linear damping and ceiling. The one place a plant is assembled, so the
    /// simulator and every model-based baseline fly the same physics.
    pub fn from_config(config: &crate::SimConfig) -> Plant {
        Plant::new(
            Hull::new(&config.hull),
            Motors::new(&config.motors),
            config.hull.linear_damping_n_s_per_m,
            config.hall.ceiling_m,
        )
    }

    /// A plant from derived hull, motors, damping and the highest sensor height.
    pub fn new(hull: Hull, motors: Motors, linear_damping_n_s_per_m: f64, ceiling_m: f64) -> Plant {
        Plant {
            max_height_m: ceiling_m - hull.height_m,
            hull,
            motors,
            linear_damping_n_s_per_m,
        }
    }

    /// The hull's derived quantities.
    pub fn hull(&self) -> &Hull {
        &self.hull
    }

    /// The motor model.
    pub fn motors(&self) -> &Motors {
        &self.motors
    }

    /// Highest sensor height before the envelope touches the ceiling, metres.
    pub fn max_height_m(&self) -> f64 {
        self.max_height_m
    }

    /// Drag force opposing the velocity, newtons.
    pub fn drag_n(&self, velocity_mps: f64) -> f64 {
        self.hull.quadratic_drag_n_s2_per_m2 * velocity_mps.abs() * velocity_mps
            + self.linear_damping_n_s_per_m * velocity_mps
    }

    fn derivative(&self, state: &PlantState, command: f64, forces: ExternalForces) -> [f64; 3] {
        let force = forces.net_lift_n + self.motors.thrust_n(state.rotor_speed) + forces.gust_n
            - self.drag_n(state.velocity_mps);
        let mut acceleration = force / self.hull.effective_mass_kg();
        // Normal force of a surface the hull rests against.
        let on_floor = state.height_m <= 0.0 && state.velocity_mps <= 0.0 && acceleration < 0.0;
        let on_ceiling =
            state.height_m >= self.max_height_m && state.velocity_mps >= 0.0 && acceleration > 0.0;
        if on_floor || on_ceiling {
            acceleration = 0.0;
        }
        [
            state.velocity_mps,
            acceleration,
            self.motors.speed_rate(state.rotor_speed, command),
        ]
    }

    /// Advance `state` by `dt_s` with RK4; returns the impact if the step ends in a new contact.
    pub fn step(
        &self,
        state: &mut PlantState,
        command: f64,
        forces: ExternalForces,
        dt_s: f64,
    ) -> Option<(Surface, f64)> {
        let was_touching = self.touching(state);
        let offset = |s: &PlantState, k: &[f64; 3], h: f64| PlantState {
            height_m: s.height_m + h * k[0],
            velocity_mps: s.velocity_mps + h * k[1],
            rotor_speed: s.rotor_speed + h * k[2],
        };
        let k1 = self.derivative(state, command, forces);
        let k2 = self.derivative(&offset(state, &k1, dt_s / 2.0), command, forces);
        let k3 = self.derivative(&offset(state, &k2, dt_s / 2.0), command, forces);
        let k4 = self.derivative(&offset(state, &k3, dt_s), command, forces);
        let blend = |i: usize| (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) * dt_s / 6.0;
        state.height_m += blend(0);
        state.velocity_mps += blend(1);
        state.rotor_speed += blend(2);

        let mut impact = None;
        if state.height_m <= 0.0 {
            let speed = (-state.velocity_mps).max(0.0);
            state.height_m = 0.0;
            state.velocity_mps = state.velocity_mps.max(0.0);
            impact = Some((Surface::Floor, speed));
        } else if state.height_m >= self.max_height_m {
            let speed = state.velocity_mps.max(0.0);
            state.height_m = self.max_height_m;
            state.velocity_mps = state.velocity_mps.min(0.0);
            impact = Some((Surface::Ceiling, speed));
        }
        if was_touching {
            None
        } else {
            impact
        }
    }

    /// Whether the hull rests against floor or ceiling.
    pub fn touching(&self, state: &PlantState) -> bool {
        state.height_m <= 0.0 || state.height_m >= self.max_height_m
    }
}
