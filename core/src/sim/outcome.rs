//! How a closed-loop run ends, for each ego.

use serde::{Deserialize, Serialize};

/// What an ego hit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Hit {
    /// An uncontrolled obstacle, by its index in the scenario file's obstacle list.
    Obstacle { index: usize },
    /// A road boundary by index in the road file (road departure).
    Road { index: usize },
    /// Another controlled ego, by ego index (0 = the scenario's ego, then the `cooperative`
    /// obstacles in their order).
    Ego { index: usize },
}

/// How a run ended for one ego.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "result", rename_all = "snake_case")]
pub enum Outcome {
    /// No collision until the distances to all obstacles (and other egos) stopped decreasing,
    /// or the time limit.
    Success { t_end: f64, reason: EndReason },
    /// A collision.
    Collision {
        t: f64,
        with: Hit,
        /// Whether the contact region touches the ego's driver zone.
        driver_zone: bool,
        /// Centroid of the contact region (world, m).
        contact: [f64; 2],
        /// Speed of the ego at impact (m/s).
        ego_speed: f64,
        /// Speed of the ego relative to what it hits, at impact (m/s; their centres' world
        /// velocities; the ego's own for the road): the impact's severity, which mitigation
        /// mode minimises last.
        relative_speed: f64,
    },
    /// Not in a collision, but the run stopped at time `t` because another ego collided.
    Stopped { t: f64 },
}

impl Outcome {
    pub fn is_success(&self) -> bool {
        matches!(self, Outcome::Success { .. })
    }
    pub fn is_collision(&self) -> bool {
        matches!(self, Outcome::Collision { .. })
    }
    pub fn driver_hit(&self) -> bool {
        matches!(self, Outcome::Collision { driver_zone: true, .. })
    }
    /// One line for humans.
    pub fn summary(&self) -> String {
        match self {
            Outcome::Success { t_end, reason } => format!("success (no collision; ended at t = {t_end:.2} s: {reason})"),
            Outcome::Stopped { t } => format!("no collision (run stopped at t = {t:.2} s by another ego's collision)"),
            Outcome::Collision {
                t,
                with,
                driver_zone,
                contact,
                ego_speed,
                relative_speed,
            } => {
                let w = match with {
                    Hit::Obstacle { index } => format!("obstacle {index}"),
                    Hit::Road { index } => format!("road boundary {index}"),
                    Hit::Ego { index } => format!("ego {index}"),
                };
                format!(
                    "collision with {w} at t = {t:.2} s, contact at ({:.2}, {:.2}), ego speed {ego_speed:.1} m/s ({relative_speed:.1} m/s relative), driver zone {}",
                    contact[0],
                    contact[1],
                    if *driver_zone { "HIT" } else { "not hit" }
                )
            }
        }
    }
}

/// Why a successful run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    /// The paper's criterion: distances to all obstacles non-decreasing.
    DistancesNonDecreasing,
    /// The time limit.
    TimeLimit,
    /// The strict rule's fixed end (`strict_until`), without contact before it.
    FixedTime,
}

impl std::fmt::Display for EndReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            EndReason::DistancesNonDecreasing => "distances to all obstacles non-decreasing",
            EndReason::TimeLimit => "time limit",
            EndReason::FixedTime => "no contact until the strict rule's end",
        })
    }
}
