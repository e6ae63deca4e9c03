//! The paper's reference numbers (Shang & Eskandarian 2023), in one table: per scenario for the
//! unicycle model (Tables 1 and 2), averages per model, and the baselines (Tables 1 and 3). All
//! in percent.

/// The paper's scenarios: id → scenario file under the networks folder.
pub const SCENARIOS: [(u32, &str); 8] = [
    (1, "highway-3lane/scenario-1.toml"),
    (2, "highway-merge/scenario-2.toml"),
    (3, "highway-2lane/scenario-3.toml"),
    (4, "highway-3lane/scenario-4.toml"),
    (5, "intersection/scenario-5.toml"),
    (6, "intersection/scenario-6.toml"),
    (7, "curved-road/scenario-7.toml"),
    (8, "two-lane-two-way/scenario-8.toml"),
];

/// Table 1, unicycle: success rate per scenario 1–8 with protection on.
pub const SUCCESS_ON: [f64; 8] = [50.0, 41.67, 33.0, 75.0, 87.5, 33.0, 87.75, 45.83];
/// Table 1, unicycle: success rate per scenario with protection off.
pub const SUCCESS_OFF: [f64; 8] = [41.67, 62.5, 50.0, 75.0, 70.83, 41.67, 75.0, 45.83];
/// Table 1, unicycle: success rate per scenario of HJ reachability.
pub const SUCCESS_HJ: [f64; 8] = [25.0, 20.83, 29.17, 75.0, 66.67, 8.33, 33.33, 29.17];
/// Table 2, unicycle: driver-position collision rate per scenario with protection on.
pub const DRIVER_ON: [f64; 8] = [12.5, 0.0, 4.17, 4.17, 0.0, 12.5, 4.17, 12.5];
/// Table 2, unicycle: driver-position collision rate per scenario with protection off.
pub const DRIVER_OFF: [f64; 8] = [20.83, 0.0, 25.0, 8.33, 0.0, 12.5, 0.0, 20.83];

/// A model's averages over all cases.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Averages {
    pub success_on: f64,
    pub success_off: f64,
    pub driver_on: f64,
    pub driver_off: f64,
}

/// The averages of APF+MPC, unicycle model.
pub const UNICYCLE: Averages = Averages {
    success_on: 56.71,
    success_off: 57.81,
    driver_on: 6.24,
    driver_off: 10.94,
};
/// The averages of APF+MPC, bicycle model (the paper gives no per-scenario values for it).
pub const BICYCLE: Averages = Averages {
    success_on: 41.67,
    success_off: 42.71,
    driver_on: 10.94,
    driver_off: 19.79,
};

/// Whether the scenarios `ids` are the paper's whole study (all of 1–8), so that its averages
/// stand beside ours: those of a subset would be compared with the paper's over all eight.
pub fn covers_study(ids: &[u32]) -> bool {
    (1..=SUCCESS_ON.len() as u32).all(|id| ids.contains(&id))
}

/// The averages of a model ("unicycle" or "bicycle").
pub fn averages(model: &str) -> Option<Averages> {
    match model {
        "unicycle" => Some(UNICYCLE),
        "bicycle" => Some(BICYCLE),
        _ => None,
    }
}

/// HJ reachability's average success rate (unicycle, Table 1).
pub const HJ_SUCCESS: f64 = 35.94;
/// GA+APF (unicycle, 60 s per case, Table 3): success and driver-position collision rate.
pub const GA: [f64; 2] = [48.95, 1.04];
/// What protection changes (unicycle): the success rate in points, the driver-position
/// collision rate relative to protection off.
pub const PROTECTION_EFFECT: &str = "−1.10 points and −43 %";
