//! The controller FMU's configuration and variable table.

use crate::models::params::{
    core_failures, core_ranges, input_ranges, param, plant_params, state_vars, HasPlant, Param, ParamSet, PlantConfig,
};
use crate::variables::{InitialDependencies, Range, Table, TableBuilder, Type, Variability, ANY};
use ecam_core::limits::FieldError;
use ecam_core::mpc::MpcSettings;
use ecam_core::scene::EgoBody;
use std::sync::OnceLock;

/// Number of obstacle slots.
pub const N_OBS: usize = 4;
/// Number of slots for other controlled egos of a decentralised scheme: each controller sees
/// them, with their current inputs, as charged vehicles of the ego's size.
pub const N_OTHER_EGOS: usize = 2;
/// Number of lane-edge lines that can be given as parameters.
pub const N_LINES: usize = 4;
/// Most egos of the cooperative controller (`n_egos`).
pub const MAX_EGOS: usize = 4;

/// Everything the controller is built from, besides the road.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerConfig {
    pub plant: PlantConfig,
    pub settings: MpcSettings,
    pub body: EgoBody,
    /// Driver protection: the driver's point charge is `settings.charges.q_driver` when on, 0 when off.
    pub protection: bool,
    pub compensate_lag: bool,
    pub substeps: usize,
    pub n_egos: usize,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            plant: PlantConfig::default(),
            settings: MpcSettings::default(),
            body: EgoBody::default(),
            protection: true,
            compensate_lag: false,
            substeps: 10,
            n_egos: 1,
        }
    }
}

impl HasPlant for ControllerConfig {
    fn plant(&mut self) -> &mut PlantConfig {
        &mut self.plant
    }
}

impl ControllerConfig {
    /// The settings the controller runs with (Q = 0 without protection).
    pub fn mpc_settings(&self) -> MpcSettings {
        let mut s = self.settings.clone();
        if !self.protection {
            s.charges.q_driver = 0.0;
        }
        s
    }
    /// ecam-core's validation: every failing field (a path in this struct), its value and why.
    pub fn failures(&self) -> Vec<FieldError> {
        let mut f = core_failures("settings.", &self.settings);
        f.extend(core_failures("body.", &self.body));
        f.extend(self.plant.failures());
        f
    }
    /// ecam-core's ranges of the fields it validates (paths in this struct).
    pub fn ranges(&self) -> Vec<(String, Range)> {
        let mut r = core_ranges("settings.", &self.settings);
        r.extend(core_ranges("body.", &self.body));
        r.extend(self.plant.ranges());
        r
    }
}

/// The variables of the controller and where each one is.
#[derive(Debug)]
pub struct Layout {
    pub table: Table,
    pub params: ParamSet<ControllerConfig>,
    pub road_file: usize,
    /// per line: active, ax, ay, bx, by, offroad_left
    pub lines: [[usize; 6]; N_LINES],
    /// per ego: X, Y, psi, u, v, r
    pub egos: [[usize; 6]; MAX_EGOS],
    /// per obstacle: X, Y, psi, u, r, a, length, width, weight, active
    pub obs: [[usize; 10]; N_OBS],
    /// per other ego: X, Y, psi, u, r, a, active
    pub others: [[usize; 7]; N_OTHER_EGOS],
    /// per ego: r, a, F_xT, delta
    pub u: [[usize; 4]; MAX_EGOS],
    /// per ego: predicted X, Y, psi, u, v, r
    pub pred: [[usize; 6]; MAX_EGOS],
    pub energy: usize,
    pub energy_next: usize,
    pub cost: usize,
    pub status: usize,
    pub iterations: usize,
    pub solve_time: usize,
    pub predicted_collision: usize,
    pub cpu_time: usize,
}

/// The range of a field ecam-core validates comes from ecam-core ([`ParamSet::declare`]).
const CORE: Range = ANY;
/// An obstacle's length or width (ecam-core's `limits::SIZE`).
const RANGE_SIZE: Range = (Some(ecam_core::limits::SIZE.lo), Some(ecam_core::limits::SIZE.hi));

type Cfg = ControllerConfig;

/// One line per configuration field (ranges of the fields ecam-core validates: `CORE`, filled
/// in from ecam-core's rules). Their value references are released (`fmu/value-references.txt`):
/// a new parameter is declared after every released variable, not added here.
#[rustfmt::skip]
fn controller_params() -> Vec<Param<ControllerConfig>> {
    let mut p = plant_params();
    p.extend([
        param!(Cfg, "N", Count, None, CORE, "prediction horizon N (stages)", settings.horizon),
        param!(Cfg, "T", Real, Some("s"), CORE, "MPC time step T of the prediction z_{k+1} = z_k + f(z_k, u_k) T (> 0); use it as the communication step size", settings.dt),
        param!(Cfg, "max_iter", Count, None, CORE, "SQP iteration limit per control step", settings.max_iter),
        param!(Cfg, "time_limit", Real, Some("s"), CORE, "wall-clock limit per control step (0 = none; > 0 makes results depend on the machine's speed)", settings.time_limit),
        param!(Cfg, "tol", Real, Some("1"), CORE, "SQP tolerance (> 0): stop when the infinity norm of the range-scaled projected gradient falls below it", settings.tol),
        param!(Cfg, "penalty_weight", Real, Some("1/m2"), CORE, "weight rho of the collision penalty rho * sum(depth^2) added to the energy", settings.penalty_weight),
        param!(Cfg, "mitigation.enabled", Flag, None, ANY, "mitigation mode: when the collision is unavoidable, choose the plan by its predicted first contact (driver zone, margin, relative speed)", settings.mitigation.enabled),
        param!(Cfg, "mitigation.contact_step", Real, Some("s"), CORE, "sub-step of the rollout that locates the first contact (<= T)", settings.mitigation.contact_step),
        param!(Cfg, "mitigation.trigger", Real, Some("s"), CORE, "mitigation starts only when even the latest first contact of the escape plans is at most this far ahead", settings.mitigation.trigger),
        param!(Cfg, "mitigation.zone_margin", Real, Some("m"), CORE, "a contact closer than this to the driver zone falls short of protecting the driver", settings.mitigation.zone_margin),
        param!(Cfg, "mitigation.escape", Flag, None, ANY, "check every plan by the sub-stepped rollout; apply a free escape plan when the MPC's plan collides", settings.mitigation.escape),
        param!(Cfg, "mitigation.postpone", Real, Some("s"), CORE, "when no escape plan is free and the contact is not imminent, apply one that postpones the contact by at least this much", settings.mitigation.postpone),
        param!(Cfg, "mitigation.slowest_contact", Flag, None, ANY, "in mitigation mode, take the slowest of the contacts that keep the driver-zone margin; false: keep the MPC's plan once its contact keeps the margin", settings.mitigation.slowest_contact),
        param!(Cfg, "freeze_after_contact", Flag, None, ANY, "the stages after the first predicted contact repeat the contact stage's merit", settings.freeze_after_contact),
        param!(Cfg, "input_weight", Real, Some("1"), CORE, "regularisation weight on the range-scaled inputs", settings.input_weight),
        param!(Cfg, "multi_start", Flag, None, ANY, "try extra initial plans on the first step and when a collision is newly predicted", settings.multi_start),
        param!(Cfg, "dynamics_curvature", Flag, None, ANY, "add the dynamics' second derivatives (adjoint-weighted, clipped positive semidefinite per stage) to the SQP's Hessian; false = Gauss-Newton", settings.dynamics_curvature),
        param!(Cfg, "qp", Qp, None, ANY, "QP backend: auto (dense box QP up to 64 condensed variables, Riccati above), boxqp, clarabel or riccati", settings.qp),
        param!(Cfg, "protection", Flag, None, ANY, "driver protection: the driver's point charge is Q when true, 0 when false", protection),
        param!(Cfg, "Q", Real, Some("C"), CORE, "driver's point charge Q when protection is on (the paper: 3 C)", settings.charges.q_driver),
        param!(Cfg, "lambda_ego", Real, Some("C/m"), CORE, "line charge density of the ego's sides (Coulomb constant folded in)", settings.charges.lambda_ego),
        param!(Cfg, "lambda_obstacle", Real, Some("C/m"), CORE, "line charge density of every obstacle side", settings.charges.lambda_obstacle),
        param!(Cfg, "lambda_road", Real, Some("C/m"), CORE, "line charge density of the road structures", settings.charges.lambda_road),
        param!(Cfg, "w_obstacle", Real, Some("1"), CORE, "weight w_o of the obstacle energies", settings.charges.w_obstacle),
        param!(Cfg, "w_road", Real, Some("1"), CORE, "weight w_r of the road-structure energies", settings.charges.w_road),
        param!(Cfg, "d0_road", Real, Some("m"), CORE, "zero-potential distance of the infinite and semi-infinite road line charges (> 0; shifts the energy by a constant)", settings.charges.d0_road),
        param!(Cfg, "driver_penalty", Real, Some("1"), CORE, "extra collision penalty on an overlap with the driver zone, per coulomb of Q (0 = off)", settings.charges.driver_penalty),
        param!(Cfg, "ego_length", Real, Some("m"), CORE, "length of each ego's footprint", body.length),
        param!(Cfg, "ego_width", Real, Some("m"), CORE, "width of each ego's footprint", body.width),
        param!(Cfg, "driver_seat.x", Real, Some("m"), ANY, "driver's seat in the body frame: x forward of the centre", body.driver_seat[0]),
        param!(Cfg, "driver_seat.y", Real, Some("m"), ANY, "driver's seat in the body frame: y left of the centre", body.driver_seat[1]),
        param!(Cfg, "driver_zone_half.x", Real, Some("m"), CORE, "half-length of the driver zone around the seat", body.driver_zone_half[0]),
        param!(Cfg, "driver_zone_half.y", Real, Some("m"), CORE, "half-width of the driver zone around the seat", body.driver_zone_half[1]),
        param!(Cfg, "compensate_lag", Flag, None, ANY, "false: doStep(t, h) plans from the inputs at t and outputs that plan's first control; true: for importers whose connections pass values once per step (libcosim), the controller first predicts the egos (its model, RK4 with `substeps`) and the obstacles over [t, t+h] under its current output and plans from the prediction, so the output at t+h is the control for [t+h, t+2h); the first control is computed in initialization mode", compensate_lag),
        param!(Cfg, "substeps", Count, None, (Some(1.0), Some(10000.0)), "RK4 sub-steps per communication step of the prediction used by compensate_lag (match the vehicle FMU's)", substeps),
        param!(Cfg, "n_egos", Count, None, (Some(1.0), Some(MAX_EGOS as f64)), "structural parameter: the number of egos planned jointly (1 = ego.* only; k > 1: one cooperative MPC over ego.*, ego1.*, ..., their mutual energies included, outputs u.*, u1.*, ...)", n_egos),
    ]);
    p
}

fn ego_prefix(k: usize, base: &str) -> String {
    if k == 0 {
        base.to_string()
    } else {
        format!("{base}{k}")
    }
}

fn build() -> Layout {
    let mut b = TableBuilder::default();
    let default = ControllerConfig::default();
    let params = ParamSet::declare(controller_params(), &default, &default.ranges(), &mut b);
    let road_file = b.parameter(
        "road_file",
        None,
        crate::variables::Start::String(String::new()),
        ANY,
        "road description: a road.toml inside the FMU's resources/ folder (e.g. highway-3lane/road.toml) or an absolute path, at most 4 MiB; empty = none (only the road.line* parameters)",
    );
    let mut lines = [[0; 6]; N_LINES];
    for (l, li) in lines.iter_mut().enumerate() {
        let real = |b: &mut TableBuilder, n: &str, x: f64, d: String| {
            b.parameter(&format!("road.line{l}.{n}"), Some("m"), crate::variables::Start::Real(x), ANY, &d)
        };
        let flag = |b: &mut TableBuilder, n: &str, d: String| {
            b.parameter(&format!("road.line{l}.{n}"), None, crate::variables::Start::Boolean(false), ANY, &d)
        };
        *li = [
            flag(
                &mut b,
                "active",
                format!("use lane-edge line {l} (an infinite line charge through a and b, added to road_file's boundaries)"),
            ),
            real(&mut b, "ax", 0.0, format!("line {l}: X of point a")),
            real(&mut b, "ay", 0.0, format!("line {l}: Y of point a")),
            real(&mut b, "bx", 100.0, format!("line {l}: X of point b (b != a)")),
            real(&mut b, "by", 0.0, format!("line {l}: Y of point b")),
            flag(
                &mut b,
                "offroad_left",
                format!("line {l}: the off-road side is left of a->b (true) or right (false)"),
            ),
        ];
    }
    let state = state_vars();
    let (yaw_rate, accel, weight) = input_ranges();
    let mut egos = [[0; 6]; MAX_EGOS];
    for (k, e) in egos.iter_mut().enumerate() {
        let who = if k == 0 {
            "ego".to_string()
        } else {
            format!("ego {k} (used when n_egos > {k})")
        };
        for (i, (n, unit, d, range)) in state.iter().enumerate() {
            e[i] = b.real_in(format!("{}.{n}", ego_prefix(k, "ego")), unit, 0.0, *range, &format!("{who}: {d}"));
        }
    }
    let mut obs = [[0; 10]; N_OBS];
    for (o, r) in obs.iter_mut().enumerate() {
        let p = format!("obs{o}");
        let d = |s: &str| format!("obstacle {o}: {s}");
        *r = [
            b.real_in(format!("{p}.X"), "m", 0.0, state[0].3, &d("position X")),
            b.real_in(format!("{p}.Y"), "m", 0.0, state[1].3, &d("position Y")),
            b.real_in(format!("{p}.psi"), "rad", 0.0, state[2].3, &d("heading psi")),
            b.real_in(format!("{p}.u"), "m/s", 0.0, state[3].3, &d("speed u")),
            b.real_in(
                format!("{p}.r_in"),
                "rad/s",
                0.0,
                yaw_rate,
                &d("known yaw-rate input r, held over the prediction"),
            ),
            b.real_in(
                format!("{p}.a_in"),
                "m/s2",
                0.0,
                accel,
                &d("known acceleration input a, held over the prediction"),
            ),
            b.real_in(format!("{p}.length"), "m", 4.5, RANGE_SIZE, &d("length")),
            b.real_in(format!("{p}.width"), "m", 1.8, RANGE_SIZE, &d("width")),
            b.real_in(format!("{p}.weight"), "1", 1.0, weight, &d("weight multiplier of its energy")),
            b.bool_in(format!("{p}.active"), &d("present (inactive slots are ignored)")),
        ];
    }
    let mut others = [[0; 7]; N_OTHER_EGOS];
    for (k, r) in others.iter_mut().enumerate() {
        let p = format!("other{k}");
        let d = |s: &str| format!("other ego {k}: {s}");
        *r = [
            b.real_in(format!("{p}.X"), "m", 0.0, state[0].3, &d("position X")),
            b.real_in(format!("{p}.Y"), "m", 0.0, state[1].3, &d("position Y")),
            b.real_in(format!("{p}.psi"), "rad", 0.0, state[2].3, &d("heading psi")),
            b.real_in(format!("{p}.u"), "m/s", 0.0, state[3].3, &d("speed u")),
            b.real_in(format!("{p}.r_in"), "rad/s", 0.0, yaw_rate, &d("its current yaw-rate input (connect its controller's u.r), held over the prediction")),
            b.real_in(format!("{p}.a_in"), "m/s2", 0.0, accel, &d("its current acceleration input (connect its controller's u.a), held over the prediction")),
            b.bool_in(format!("{p}.active"), &d("present: a charged vehicle of the ego's size in this controller's scene (a decentralised scheme; n_egos > 1 plans jointly instead)")),
        ];
    }
    let dep = || InitialDependencies::AllKnowns;
    let disc = Variability::Discrete;
    let mut u = [[0; 4]; MAX_EGOS];
    let mut pred = [[0; 6]; MAX_EGOS];
    for k in 0..MAX_EGOS {
        let (pu, pp) = (ego_prefix(k, "u"), ego_prefix(k, "pred"));
        let whose = if k == 0 {
            "the plan".to_string()
        } else {
            format!("ego {k}'s plan (0 when n_egos <= {k})")
        };
        let controls = [
            ("r", "rad/s", "yaw rate r (unicycle; 0 for the bicycle)"),
            ("a", "m/s2", "acceleration a (unicycle; 0 for the bicycle)"),
            ("F_xT", "N", "total longitudinal tyre force F_xT (bicycle; 0 for the unicycle)"),
            ("delta", "rad", "steering angle delta (bicycle; 0 for the unicycle)"),
        ];
        for (i, (n, unit, d)) in controls.iter().enumerate() {
            u[k][i] = b.output(
                format!("{pu}.{n}"),
                Type::Real,
                Some(unit),
                disc,
                dep(),
                &format!("first control of {whose}: {d}"),
            );
        }
        for (i, (n, unit, _, _)) in state.iter().enumerate() {
            let d = format!("predicted next state z_1 of {whose} (Euler step of length T): {n}");
            pred[k][i] = b.output(format!("{pp}.{n}"), Type::Real, Some(unit), disc, dep(), &d);
        }
    }
    let real_out = |b: &mut TableBuilder, n: &str, unit: &'static str, d: &str| b.output(n.into(), Type::Real, Some(unit), disc, dep(), d);
    let energy = real_out(
        &mut b,
        "energy",
        "1",
        "potential energy of the plan: sum_k E(z_k), k = 1..N (k = 1 units; all egos and their mutual energies when n_egos > 1)",
    );
    let energy_next = real_out(&mut b, "energy_next", "1", "potential energy E(z_1) at the predicted next state");
    let cost = real_out(&mut b, "cost", "1", "merit of the plan: energy + penalty + regularisation");
    let status = b.output("status".into(), Type::Integer, None, disc, dep(), "solver status: 0 converged, 1 iteration limit, 2 time limit, 3 stalled, 4 fallback shifted plan, 5 fallback braking; -1 before the first solve");
    let iterations = b.output(
        "iterations".into(),
        Type::Integer,
        None,
        disc,
        dep(),
        "SQP iterations of the last solve",
    );
    let solve_time = real_out(&mut b, "solve_time", "s", "wall-clock time of the last solve");
    let predicted_collision = b.output(
        "predicted_collision".into(),
        Type::Boolean,
        None,
        disc,
        dep(),
        "the plan still overlaps an obstacle, another ego or leaves the road somewhere on the horizon",
    );
    // last, so that the value references before it stay those of earlier versions
    let cpu_time = real_out(
        &mut b,
        "cpu_time",
        "s",
        "the thread's CPU time of the last solve: solve_time less the time the thread waited for a core (0 where the platform has no thread clock)",
    );
    let table = b.finish(
        "ecam_controller",
        "ecam emergency collision avoidance controller: APF+MPC (potential-energy cost of line charges, Shang & Eskandarian 2023)",
        "fmi2DoStep(t, h) runs one MPC step from the inputs as set at t (the state of the egos and the obstacles at t) and sets the outputs to that plan's first control, predicted next state, energies and status; they are readable after the step. An importer that steps the controller first, reads its outputs and then steps the plant over [t, t+h] with them reproduces the native closed loop exactly. With compensate_lag = true (for importers whose connections pass values once per step) the output at t+h is instead the plan from the state predicted at t+h. With n_egos = k > 1 one cooperative MPC plans for the k egos ego.*, ego1.*, ... jointly.",
    );
    Layout {
        table,
        params,
        road_file,
        lines,
        egos,
        obs,
        others,
        u,
        pred,
        energy,
        energy_next,
        cost,
        status,
        iterations,
        solve_time,
        predicted_collision,
        cpu_time,
    }
}

/// The controller's layout (built once).
pub fn layout() -> &'static Layout {
    static L: OnceLock<Layout> = OnceLock::new();
    L.get_or_init(build)
}
