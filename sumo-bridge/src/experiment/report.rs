//! What an experiment reports (the JSON of `ecam sumo --json`). Times `t` are seconds after the
//! insertion of the egos (t = 0 at their declared states); `sumo_t` is SUMO's own clock (the time
//! in its FCD and collision files). Ego states are ecam's: the centre and ψ (rad CCW from east);
//! `sumo_pose` is SUMO's: the front bumper and the angle (degrees clockwise from north).

use crate::scenario::Control;
use crate::session::SumoCollision;
use serde::Serialize;

/// How an ego's run ended.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "result", rename_all = "snake_case")]
pub enum EgoOutcome {
    Success {
        t_end: f64,
    },
    Collision {
        t: f64,
        /// the other vehicle's SUMO id, or "road boundary i"
        with: String,
        /// whether the contact region touches the driver zone
        driver_zone: bool,
        ego_speed: f64,
        /// the ego's speed relative to what it hits (m/s; its own for the road)
        relative_speed: f64,
    },
    /// No collision, but the emergency the experiment declares did not happen as declared (a
    /// trigger never fired, a rule breaker collided with a third party): not a success.
    Inconclusive {
        t_end: f64,
        reason: String,
    },
    /// It reached the end of its route and left the network (no collision until then).
    Arrived {
        t: f64,
    },
    Vanished {
        t: f64,
    },
    /// SUMO teleported the ego (the reason as SUMO gives it).
    Teleported {
        t: f64,
        reason: String,
    },
}

impl EgoOutcome {
    pub fn is_success(&self) -> bool {
        matches!(self, EgoOutcome::Success { .. } | EgoOutcome::Arrived { .. })
    }
    pub fn summary(&self) -> String {
        match self {
            EgoOutcome::Success { t_end } => format!("success (no collision until t = {t_end:.2} s)"),
            EgoOutcome::Collision {
                t,
                with,
                driver_zone,
                ego_speed,
                relative_speed,
            } => format!(
                "collision with {with} at t = {t:.2} s, ego speed {ego_speed:.1} m/s ({relative_speed:.1} m/s relative), driver zone {}",
                if *driver_zone { "HIT" } else { "not hit" }
            ),
            EgoOutcome::Inconclusive { t_end, reason } => {
                format!("inconclusive (no collision until t = {t_end:.2} s, but {reason})")
            }
            EgoOutcome::Arrived { t } => format!("success (arrived at the end of its route at t = {t:.2} s)"),
            EgoOutcome::Vanished { t } => format!("vanished from SUMO at t = {t:.2} s"),
            EgoOutcome::Teleported { t, reason } => format!("teleported by SUMO at t = {t:.2} s ({reason})"),
        }
    }
}

/// A collision SUMO reported for an ego.
#[derive(Clone, Debug, Serialize)]
pub struct SumoReported {
    pub t: f64,
    pub with: String,
    /// SUMO's collision type (collision, frontal, side, junction, ...)
    pub kind: String,
    /// whether ecam's footprints of the two overlap at that step
    pub footprints_overlap: bool,
}

/// Who drives an ego at a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// SUMO's driver model.
    Sumo,
    /// ecam's MPC (engaged by the TTC rule).
    Ecam,
    /// The bridge's tracking controller, back to a lane centre before the hand-back.
    Returning,
}

#[derive(Clone, Debug, Serialize)]
pub struct EgoSample {
    pub t: f64,
    pub sumo_t: f64,
    /// ecam state [X, Y, ψ, u] at t (centre, rad CCW from east)
    pub state: [f64; 4],
    /// the same pose in SUMO's convention: [front bumper x, y, angle (deg CW from north)]
    pub sumo_pose: [f64; 3],
    pub mode: Mode,
    /// driven by ecam's MPC over [t, t + dt)
    pub engaged: bool,
    /// input applied over [t, t + dt) while the bridge drives the ego (MPC or tracking)
    pub u: Option<[f64; 2]>,
    pub ttc: Option<f64>,
    /// vehicles in the ego's context (its surroundings) at t
    pub context: usize,
}

/// An ego handed back to SUMO.
#[derive(Clone, Debug, Serialize)]
pub struct Release {
    pub t: f64,
    pub sumo_t: f64,
    pub lane: String,
    /// lateral offset from the lane centre (m) and speed (m/s) at the hand-back
    pub lateral: f64,
    pub speed: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct EgoReport {
    pub id: String,
    pub control: Control,
    pub outcome: EgoOutcome,
    /// the first collision SUMO reported for this ego (its lane-based check)
    pub sumo_reported: Option<SumoReported>,
    pub engaged_at: Option<f64>,
    pub releases: Vec<Release>,
    pub samples: Vec<EgoSample>,
    pub solve_time_max: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Event {
    pub t: f64,
    pub sumo_t: f64,
    pub vehicle: String,
    pub what: String,
}

/// A collision SUMO reported, once per pair of vehicles (it repeats it at every step the two
/// overlap, with `collision.action warn`).
#[derive(Clone, Debug, Serialize)]
pub struct CollisionRecord {
    pub t: f64,
    pub sumo_t: f64,
    #[serde(flatten)]
    pub collision: SumoCollision,
    /// steps at which SUMO reported it
    pub steps: usize,
}

/// The standalone simulator on the same case file, for comparison.
#[derive(Clone, Debug, Serialize)]
pub struct Standalone {
    pub outcomes: Vec<String>,
    pub success: Vec<bool>,
    /// per ego: [t, X, Y, ψ, u]
    pub trajectories: Vec<Vec<[f64; 5]>>,
}

#[derive(Clone, Debug, Serialize)]
pub struct CostStats {
    pub steps: usize,
    pub mean_us: f64,
    pub max_us: f64,
    pub mean_context_vehicles: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub scenario: String,
    pub name: String,
    pub dt: f64,
    pub steps: usize,
    /// SUMO's time at t = 0
    pub sumo_time_offset: f64,
    /// why the run ended: "t_max", "steps", "all egos done", "signal SIGINT", "error: ..."
    pub ended: String,
    pub cooperative: bool,
    /// SUMO options that override the sumocfg, and other notes on the setting
    pub notes: Vec<String>,
    /// the SUMO command line
    pub sumo_command: Vec<String>,
    pub egos: Vec<EgoReport>,
    pub events: Vec<Event>,
    pub sumo_collisions: Vec<CollisionRecord>,
    /// the bridge's own cost per step: context reads + conversion + ego writes
    pub bridge_cost: CostStats,
    pub standalone: Option<Standalone>,
}

impl Report {
    /// Whether the run was cut short by an error.
    pub fn failed(&self) -> bool {
        self.ended.starts_with("error")
    }
}
