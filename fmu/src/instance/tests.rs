use super::*;
use crate::models::controller::{layout, ControllerConfig};
use crate::models::vehicle;
use crate::snapshot::Snapshot;
use ecam_core::model::{ModelKind, VehicleModel};
use ecam_core::mpc::Controller;
use std::sync::{Arc, Mutex};

type Log = Arc<Mutex<Vec<(Status, String)>>>;

fn inst_with(kind: FmuKind, logging: bool) -> (Instance, Log) {
    let log: Log = Arc::new(Mutex::new(vec![]));
    let l2 = log.clone();
    let f: LogFn = Box::new(move |s, _c, m| {
        if let Ok(mut v) = l2.lock() {
            v.push((s, m.to_string()));
        }
    });
    let i = Instance::new("test", true, kind.guid(), None, f, logging).expect("instantiate");
    (i, log)
}

fn inst(kind: FmuKind) -> (Instance, Log) {
    inst_with(kind, false)
}

fn vr(kind: FmuKind, name: &str) -> u32 {
    kind.table().vr(name).unwrap_or_else(|| panic!("no variable {name}"))
}

fn set(i: &mut Instance, n: &str, x: f64) {
    assert_eq!(i.set_real(&[vr(i.kind, n)], &[x]), Status::Ok, "{n} = {x}");
}

fn init(i: &mut Instance) {
    assert_eq!(i.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    assert_eq!(i.exit_initialization_mode(), Status::Ok);
}

fn messages(log: &Log) -> Vec<(Status, String)> {
    log.lock().map(|l| l.clone()).unwrap_or_default()
}

/// Case I's controller with a lane edge: ego, obstacle 0 crossing.
fn case_i_controller() -> Instance {
    let k = FmuKind::Controller;
    let (mut i, _) = inst(k);
    for (n, x) in [
        ("ego.X", 7.0),
        ("ego.Y", 5.4),
        ("ego.u", 25.0),
        ("obs0.X", 9.0),
        ("obs0.Y", 9.0),
        ("obs0.u", 25.0),
        ("obs0.r_in", -std::f64::consts::FRAC_PI_2),
        ("obs0.a_in", 3.0),
    ] {
        set(&mut i, n, x);
    }
    assert_eq!(
        i.set_boolean(&[vr(k, "obs0.active"), vr(k, "road.line0.active")], &[true, true]),
        Status::Ok
    );
    i
}

#[test]
fn other_egos_enter_the_scene_as_charged_vehicles() {
    let k = FmuKind::Controller;
    let l = layout();
    let run = |mode: u8| -> (f64, f64) {
        let (mut i, _) = inst(k);
        set(&mut i, "ego.X", 4.0);
        set(&mut i, "ego.Y", 5.4);
        set(&mut i, "ego.u", 30.0);
        let p = if mode == 1 { "other0" } else { "obs0" };
        set(&mut i, &format!("{p}.X"), 6.0);
        set(&mut i, &format!("{p}.Y"), 1.8);
        set(&mut i, &format!("{p}.u"), 30.0);
        set(&mut i, &format!("{p}.r_in"), 0.1);
        if mode != 0 {
            assert_eq!(i.set_boolean(&[vr(k, &format!("{p}.active"))], &[true]), Status::Ok);
        }
        assert_eq!(i.set_boolean(&[vr(k, "road.line0.active")], &[true]), Status::Ok);
        init(&mut i);
        assert_eq!(i.do_step(0.0, 0.05, true), Status::Ok);
        (i.values.reals[l.u[0][0]], i.values.reals[l.energy])
    };
    let (alone, other, as_obstacle) = (run(0), run(1), run(2));
    assert_eq!(other, as_obstacle, "an other ego is an obstacle of the ego's size");
    assert_ne!(alone.1, other.1, "the other ego's charges change the energy");
}

#[test]
fn instantiate_checks_name_guid_type() {
    let l = || -> LogFn { Box::new(|_, _, _| {}) };
    let g = FmuKind::Vehicle.guid();
    assert_eq!(
        Instance::new("", true, g, None, l(), false).err(),
        Some(InstantiateError::EmptyName)
    );
    assert!(Instance::new("a", true, "{00000000-0000-0000-0000-000000000000}", None, l(), false).is_err());
    assert!(Instance::new("a", false, g, None, l(), false).is_err());
    assert!(Instance::new("a", true, g, Some("http://x"), l(), false).is_err());
    let i = Instance::new("a", true, FmuKind::Controller.guid(), Some("file:///tmp/a%20b/res"), l(), false).expect("ok");
    assert_eq!(i.resources, Some(PathBuf::from("/tmp/a b/res")));
}

#[test]
fn uri_decoding() {
    assert_eq!(uri_to_path("file:///a/b%25c").ok(), Some(PathBuf::from("/a/b%c")));
    assert_eq!(uri_to_path("file://localhost/x").ok(), Some(PathBuf::from("/x")));
    assert_eq!(uri_to_path("file:/y").ok(), Some(PathBuf::from("/y")));
    assert!(uri_to_path("file:///bad%zz").is_err());
    assert!(uri_to_path("/plain").is_err());
    // another host's file is not read as the local path //somehost/tmp/x
    let e = uri_to_path("file://somehost/tmp/x").expect_err("a host is refused");
    assert!(e.to_string().contains("names a host"), "{e}");
}

#[test]
fn illegal_calls_are_errors_and_terminate() {
    let (mut i, log) = inst(FmuKind::Vehicle);
    assert_eq!(i.do_step(0.0, 0.1, true), Status::Error);
    assert_eq!(i.state, LifeState::Terminated);
    assert!(messages(&log).iter().any(|(_, m)| m.contains("illegal call sequence")));
    assert_eq!(i.reset(), Status::Ok);
    let mut out = [0.0];
    assert_eq!(i.get_real(&[0], &mut out), Status::Error, "get in Instantiated");
    i.reset();
    assert_eq!(i.cancel_step(), Status::Error);
}

#[test]
fn vehicle_steps_and_checks_step_arguments() {
    let k = FmuKind::Vehicle;
    let (mut i, _) = inst(k);
    set(&mut i, "x0.u", 10.0);
    init(&mut i);
    assert_eq!(i.do_step(0.0, 0.5, true), Status::Ok);
    let mut x = [0.0];
    assert_eq!(i.get_real(&[vr(k, "x.X")], &mut x), Status::Ok);
    assert!((x[0] - 5.0).abs() < 1e-12);
    assert_eq!(i.do_step(0.3, 0.5, true), Status::Error, "wrong communication point");
    for h in [0.0, -1.0, f64::NAN] {
        let (mut i, _) = inst(k);
        init(&mut i);
        assert_eq!(i.do_step(0.0, h, true), Status::Error, "step {h}");
    }
}

#[test]
fn bad_values_are_rejected_without_change() {
    let k = FmuKind::Vehicle;
    let (mut i, _) = inst(k);
    assert_eq!(i.set_real(&[vr(k, "u.a"), vr(k, "u.r")], &[1.0, f64::NAN]), Status::Error);
    assert_eq!(i.values.reals[vr(k, "u.a") as usize], 0.0);
    let (mut i, _) = inst(k);
    assert_eq!(i.set_real(&[9999], &[1.0]), Status::Error);
    let (mut i, _) = inst(k);
    assert_eq!(i.set_integer(&[vr(k, "model")], &[7]), Status::Error);
    let (mut i, _) = inst(k);
    assert_eq!(i.set_real(&[vr(k, "x.X")], &[1.0]), Status::Error, "output");
    let (mut i, _) = inst(k);
    assert_eq!(i.set_integer(&[vr(k, "x0.X")], &[1]), Status::Error, "wrong type");
    let (mut i, _) = inst(k);
    init(&mut i);
    assert_eq!(i.set_real(&[vr(k, "x0.X")], &[1.0]), Status::Error, "fixed parameter after init");
}

/// Every field of `MpcSettings` (its charges included) is an FMI parameter of the controller.
#[test]
fn every_mpc_setting_is_a_parameter() {
    fn leaves(prefix: &str, v: &serde_json::Value, out: &mut Vec<String>) {
        match v {
            serde_json::Value::Object(m) => {
                for (k, x) in m {
                    leaves(&format!("{prefix}.{k}"), x, out)
                }
            }
            serde_json::Value::Array(a) => {
                for (k, x) in a.iter().enumerate() {
                    leaves(&format!("{prefix}[{k}]"), x, out)
                }
            }
            _ => out.push(prefix.to_string()),
        }
    }
    let c = ControllerConfig::default();
    let mut fields = vec![];
    for (name, v) in [
        ("settings", serde_json::to_value(&c.settings)),
        ("body", serde_json::to_value(&c.body)),
        ("plant.unicycle", serde_json::to_value(&c.plant.unicycle)),
        ("plant.bicycle", serde_json::to_value(&c.plant.bicycle)),
    ] {
        leaves(name, &v.expect("serialise"), &mut fields);
    }
    assert!(fields.len() > 30, "{fields:?}");
    let params = &layout().params;
    for f in &fields {
        assert!(params.by_field(f).is_some(), "{f} is not an FMI parameter of the controller");
    }
    for f in fields.iter().filter(|f| f.starts_with("plant.")) {
        assert!(
            vehicle::layout().params.by_field(f).is_some(),
            "{f} is not a parameter of the vehicle"
        );
    }
}

/// The declared ranges are ecam-core's (taken from its rules): just outside a bound is
/// refused, just inside accepted (an open bound itself is refused by ecam-core's validation).
#[test]
fn declared_ranges_are_core_s() {
    let params = &layout().params;
    let mut checked = 0;
    for (p, &i) in params.params.iter().zip(&params.vrs) {
        let field = p.field;
        let var = &FmuKind::Controller.table().vars[i];
        for (bound, out) in [(var.min, -1.0), (var.max, 1.0)] {
            let Some(b) = bound else { continue };
            // the contact step is also bounded by T (a rule between two fields)
            if field == "settings.mitigation.contact_step" && out > 0.0 {
                continue;
            }
            let (mut i, _) = inst(FmuKind::Controller);
            let outside = b + out * 1e-9 * b.abs().max(1.0);
            let inside = b - out * 1e-9 * b.abs().max(1.0);
            let vr = var.vr;
            let (ok_in, ok_out) = if var.ty == Type::Integer {
                (
                    i.set_integer(&[vr], &[b as i32]),
                    inst(FmuKind::Controller).0.set_integer(&[vr], &[b as i32 + out as i32]),
                )
            } else {
                (
                    i.set_real(&[vr], &[inside]),
                    inst(FmuKind::Controller).0.set_real(&[vr], &[outside]),
                )
            };
            assert_eq!(ok_in, Status::Ok, "{field}: inside {b}");
            assert_eq!(ok_out, Status::Error, "{field}: outside {b}");
            checked += 1;
        }
    }
    assert!(checked >= 50, "{checked} bounds checked");
    // an open bound: dt = 0 is in the declared [0, 1] but refused by ecam-core
    let (mut i, _) = inst(FmuKind::Controller);
    assert_eq!(i.set_real(&[vr(FmuKind::Controller, "T")], &[0.0]), Status::Error);
}

/// Setters go through ecam-core's validation, and the error names the FMI variable.
#[test]
fn setters_are_checked_by_core() {
    let k = FmuKind::Controller;
    let (mut i, log) = inst(k);
    assert_eq!(i.set_real(&[vr(k, "tol")], &[0.0]), Status::Error, "core: tol must be positive");
    let m = messages(&log);
    assert!(m.iter().any(|(_, m)| m.contains("tol = 0") && m.contains("outside")), "{m:?}");
    let (mut i, _) = inst(k);
    assert_eq!(i.set_string(&[vr(k, "qp")], &[Some("dense".into())]), Status::Error);
    let (mut i, _) = inst(k);
    assert_eq!(
        i.set_real(&[vr(k, "d0_road")], &[0.0]),
        Status::Error,
        "core: d0_road must be positive"
    );
    let (mut i, _) = inst(k);
    assert_eq!(
        i.set_real(&[vr(k, "unicycle.a_max")], &[1e300]),
        Status::Error,
        "core: a_max within 1.5 g"
    );
    let (mut i, _) = inst(k);
    assert_eq!(i.set_real(&[vr(k, "driver_zone_half.x")], &[f64::NAN]), Status::Error);
    // a combination: the seat outside a shortened footprint is refused at the build
    let (mut i, log) = inst(k);
    assert_eq!(i.set_real(&[vr(k, "ego_length")], &[0.5]), Status::Ok);
    assert_eq!(i.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    assert_eq!(i.exit_initialization_mode(), Status::Error);
    assert!(
        messages(&log).iter().any(|(_, m)| m.contains("driver_seat.x")),
        "{:?}",
        messages(&log)
    );
    // a valid set of every kind of parameter builds and steps
    let mut i = case_i_controller();
    assert_eq!(i.set_string(&[vr(k, "qp")], &[Some("riccati".into())]), Status::Ok);
    assert_eq!(i.set_integer(&[vr(k, "N")], &[12]), Status::Ok);
    for (n, x) in [
        ("mitigation.zone_margin", 0.5),
        ("lambda_road", 2.0),
        ("driver_seat.x", 0.3),
        ("unicycle.a_max", 3.0),
    ] {
        set(&mut i, n, x);
    }
    init(&mut i);
    assert_eq!(i.do_step(0.0, 0.05, true), Status::Ok);
    let mut u = [0.0];
    assert_eq!(i.get_real(&[vr(k, "u.a")], &mut u), Status::Ok);
    assert!(u[0] <= 3.0, "the unicycle's a_max is the FMI parameter's: {}", u[0]);
}

#[test]
fn status_functions() {
    let (mut i, log) = inst(FmuKind::Vehicle);
    init(&mut i);
    assert_eq!(i.get_status("fmi2GetStatus", StatusKind::DoStepStatus).0, Status::Discard);
    // a routine answer: no error message without debug logging
    assert!(messages(&log).is_empty(), "{:?}", messages(&log));
    assert_eq!(
        i.get_status("fmi2GetBooleanStatus", StatusKind::Terminated),
        (Status::Ok, StatusValue::Boolean(false))
    );
    assert_eq!(
        i.get_status("fmi2GetRealStatus", StatusKind::LastSuccessfulTime),
        (Status::Ok, StatusValue::Real(0.0))
    );
}

#[test]
fn controller_state_round_trip_reproduces_steps() {
    let mut i = case_i_controller();
    let l = layout();
    init(&mut i);
    assert_eq!(i.do_step(0.0, 0.05, true), Status::Ok);
    let snap = i.get_fmu_state(None).expect("state");
    let bytes = i.serialize_fmu_state("test", snap).expect("bytes");
    let mut outs = vec![];
    for s in 0..3 {
        assert_eq!(i.do_step(0.05 * (s + 1) as f64, 0.05, true), Status::Ok);
        outs.push((i.values.reals[l.u[0][0]], i.values.reals[l.u[0][1]]));
    }
    let restored = i.deserialize_fmu_state(&bytes, None).expect("deserialize");
    for state in [snap, restored] {
        assert_eq!(i.set_fmu_state(state), Status::Ok);
        for (s, o) in outs.iter().enumerate() {
            assert_eq!(i.do_step(0.05 * (s + 1) as f64, 0.05, true), Status::Ok);
            assert_eq!((i.values.reals[l.u[0][0]], i.values.reals[l.u[0][1]]), *o);
        }
    }
    assert_eq!(i.directional_derivative(), Status::Error);
}

/// A serialised state of `i`, with `edit` applied to its values, deserialised and set.
fn set_edited_state(i: &mut Instance, edit: impl Fn(&mut Snapshot)) -> Status {
    let s = i.get_fmu_state(None).expect("state");
    let mut snap = Snapshot::deserialize(&i.serialize_fmu_state("test", s).expect("bytes")).expect("format");
    edit(&mut snap);
    match i.deserialize_fmu_state(&snap.serialize(), None) {
        Ok(id) => i.set_fmu_state(id),
        Err(s) => s,
    }
}

/// Issue 15: deserialised states were not re-validated: substeps = 2^31 - 1 hung the next
/// fmi2DoStep, substeps = 0 was accepted, ego_length = NaN gave fmi2OK with a NaN energy.
#[test]
fn deserialised_states_are_validated_like_setters() {
    let kv = FmuKind::Vehicle;
    for bad in [i32::MAX, 0, -3] {
        let (mut v, log) = inst(kv);
        init(&mut v);
        let sub = vr(kv, "substeps") as usize;
        let t0 = std::time::Instant::now();
        assert_eq!(
            set_edited_state(&mut v, |s| s.values.ints[sub] = bad),
            Status::Error,
            "substeps = {bad}"
        );
        assert!(messages(&log).iter().any(|(_, m)| m.contains("substeps")), "{:?}", messages(&log));
        assert!(t0.elapsed().as_secs_f64() < 1.0, "refused at once");
    }
    let mut c = case_i_controller();
    init(&mut c);
    assert_eq!(c.do_step(0.0, 0.05, true), Status::Ok);
    let before = c.values.clone();
    let len = vr(FmuKind::Controller, "ego_length") as usize;
    assert_eq!(set_edited_state(&mut c, |s| s.values.reals[len] = f64::NAN), Status::Error);
    assert_eq!(c.values, before, "a refused state changes nothing");
    // a state past its own stop time
    let (mut v, log) = inst(kv);
    init(&mut v);
    assert_eq!(
        set_edited_state(&mut v, |s| {
            s.stop_time = Some(1.0);
            s.time = 2.0;
        }),
        Status::Error
    );
    assert!(!messages(&log).is_empty());
    let mut c = case_i_controller();
    init(&mut c);
    let tol = vr(FmuKind::Controller, "tol") as usize;
    assert_eq!(
        set_edited_state(&mut c, |s| s.values.reals[tol] = -1.0),
        Status::Error,
        "core's check"
    );
    let mut c = case_i_controller();
    init(&mut c);
    assert_eq!(c.do_step(0.0, 0.05, true), Status::Ok);
    // the controller's memory is checked too: a NaN in the warm-start plan is refused
    assert_eq!(
        set_edited_state(&mut c, |s| {
            // three flags, the plan's length, then u_0 (see ControllerModel::save)
            s.model[11..19].copy_from_slice(&f64::NAN.to_bits().to_le_bytes());
        }),
        Status::Error
    );
    // and a valid edit is applied
    let mut c = case_i_controller();
    init(&mut c);
    let x = vr(FmuKind::Controller, "ego.X") as usize;
    assert_eq!(set_edited_state(&mut c, |s| s.values.reals[x] = 8.0), Status::Ok);
    assert_eq!(c.values.reals[x], 8.0);
}

/// Issue 15: `logAll` promised per-step messages and sent one. Now one message per step with
/// debug logging on (for all categories or `logAll`), none without.
#[test]
fn log_all_gives_one_message_per_step() {
    for (on, cats, want) in [
        (true, vec![], 3),
        (true, vec!["logAll".to_string()], 3),
        (true, vec!["logStatusError".into()], 0),
        (false, vec![], 0),
    ] {
        let (mut v, log) = inst_with(FmuKind::Vehicle, false);
        assert_eq!(v.set_debug_logging(on, &cats), Status::Ok);
        init(&mut v);
        for k in 0..3 {
            assert_eq!(v.do_step(0.1 * k as f64, 0.1, true), Status::Ok);
        }
        let steps = messages(&log)
            .iter()
            .filter(|(s, m)| *s == Status::Ok && m.starts_with("fmi2DoStep"))
            .count();
        assert_eq!(steps, want, "logging {on}, categories {cats:?}");
    }
    let (mut v, _) = inst(FmuKind::Vehicle);
    assert_eq!(v.set_debug_logging(true, &["logEverything".into()]), Status::Error);
}

#[test]
fn bicycle_loop_matches_native() {
    let (kc, kv) = (FmuKind::Controller, FmuKind::Vehicle);
    let (mut c, _) = inst(kc);
    let (mut v, _) = inst(kv);
    assert_eq!(c.set_integer(&[vr(kc, "model")], &[1]), Status::Ok);
    assert_eq!(v.set_integer(&[vr(kv, "model")], &[1]), Status::Ok);
    let x0 = [7.0, 5.4, 0.0, 25.0];
    for (n, x) in ["X", "Y", "psi", "u"].iter().zip(x0) {
        set(&mut v, &format!("x0.{n}"), x);
    }
    assert_eq!(c.set_boolean(&[vr(kc, "road.line0.active")], &[true]), Status::Ok);
    init(&mut c);
    init(&mut v);
    let env = Env {
        resources: None,
        log: &|_, _| {},
        verbose: false,
    };
    let (config, road) = crate::models::controller::config_from(&c.values, &env).expect("config");
    let model = config.plant.model();
    assert_eq!(model.kind(), ModelKind::Bicycle);
    let mut native = Controller::new(model.clone(), config.mpc_settings(), config.body.clone(), road).expect("controller");
    let mut z = model.state_from_unicycle(x0);
    let ego: Vec<u32> = ["X", "Y", "psi", "u", "v", "r"]
        .iter()
        .map(|n| vr(kc, &format!("ego.{n}")))
        .collect();
    let xs: Vec<u32> = ["X", "Y", "psi", "u", "v", "r"].iter().map(|n| vr(kv, &format!("x.{n}"))).collect();
    let uf: Vec<u32> = ["u.F_xT", "u.delta", "u.r", "u.a"].iter().map(|n| vr(kc, n)).collect();
    for k in 0..3 {
        let t = k as f64 * 0.05;
        let mut zf = [0.0; 6];
        assert_eq!(v.get_real(&xs, &mut zf), Status::Ok);
        assert_eq!(&zf[..], &z[..]);
        assert_eq!(c.set_real(&ego, &zf), Status::Ok);
        assert_eq!(c.do_step(t, 0.05, true), Status::Ok);
        let mut u = [0.0; 4];
        assert_eq!(c.get_real(&uf, &mut u), Status::Ok);
        let out = native.step(&z, &[]).expect("native step");
        assert_eq!([u[0], u[1]], out.u);
        assert_eq!([u[2], u[3]], [0.0, 0.0], "unicycle outputs are 0 for the bicycle");
        assert_eq!(v.set_real(&[vr(kv, "u.F_xT"), vr(kv, "u.delta")], &[u[0], u[1]]), Status::Ok);
        assert_eq!(v.do_step(t, 0.05, true), Status::Ok);
        model.rk4(&mut z, &out.u, 0.05, 10);
    }
}

/// n_egos = 2 plans both egos jointly (u1.* is ego 1's control), and its FMU state (the
/// cooperative controller's memory) reproduces the steps after it.
#[test]
fn two_egos_plan_jointly_and_restore() {
    let k = FmuKind::Controller;
    let (mut i, _) = inst(k);
    assert_eq!(i.set_integer(&[vr(k, "n_egos")], &[2]), Status::Ok);
    for (n, x) in [
        ("ego.X", 4.0),
        ("ego.Y", 5.4),
        ("ego.u", 30.0),
        ("ego1.X", 6.0),
        ("ego1.Y", 1.8),
        ("ego1.u", 30.0),
    ] {
        set(&mut i, n, x);
    }
    for (n, x) in [("obs0.X", 19.5), ("obs0.Y", 5.4)] {
        set(&mut i, n, x);
    }
    assert_eq!(i.set_boolean(&[vr(k, "obs0.active")], &[true]), Status::Ok);
    init(&mut i);
    assert_eq!(i.do_step(0.0, 0.05, true), Status::Ok);
    let outs: Vec<u32> = ["u.r", "u.a", "u1.r", "u1.a", "u2.r", "energy"].iter().map(|n| vr(k, n)).collect();
    let mut u = [0.0; 6];
    assert_eq!(i.get_real(&outs, &mut u), Status::Ok);
    assert!(u[0] != 0.0 || u[1] != 0.0, "ego 0 is controlled: {u:?}");
    assert!(u[2] != 0.0 || u[3] != 0.0, "ego 1 is controlled: {u:?}");
    assert_eq!(u[4], 0.0, "ego 2 is not there");
    let state = i.get_fmu_state(None).expect("the cooperative controller's state");
    let bytes = i.serialize_fmu_state("test", state).expect("bytes");
    let run = |i: &mut Instance| -> Vec<[f64; 6]> {
        (1..4)
            .map(|s| {
                assert_eq!(i.do_step(0.05 * s as f64, 0.05, true), Status::Ok);
                let mut u = [0.0; 6];
                assert_eq!(i.get_real(&outs, &mut u), Status::Ok);
                u
            })
            .collect()
    };
    let first = run(&mut i);
    assert_eq!(i.set_fmu_state(state), Status::Ok);
    assert_eq!(run(&mut i), first, "set");
    let restored = i.deserialize_fmu_state(&bytes, None).expect("deserialize");
    assert_eq!(i.set_fmu_state(restored), Status::Ok);
    assert_eq!(run(&mut i), first, "deserialised");
}

/// Issue 15: `road_file` had no size cap (`/dev/zero` was read until out of memory).
#[test]
fn road_file_is_capped() {
    let k = FmuKind::Controller;
    for file in ["/dev/zero", "/"] {
        let (mut i, log) = inst(k);
        assert_eq!(i.set_string(&[vr(k, "road_file")], &[Some(file.into())]), Status::Ok);
        assert_eq!(i.setup_experiment(None, 0.0, None), Status::Ok);
        assert_eq!(i.enter_initialization_mode(), Status::Ok);
        assert_eq!(i.exit_initialization_mode(), Status::Error, "{file}");
        assert!(
            messages(&log).iter().any(|(_, m)| m.contains("road_file") && m.contains(file)),
            "{:?}",
            messages(&log)
        );
    }
}

/// A combination still to be completed by later sets: a get of parameters in Initialization
/// Mode reads them back (the outputs alone need the model built), and a set is refused for its
/// own variable's error even while another variable's error waits for the build.
#[test]
fn a_combination_in_progress_survives_gets_and_refuses_the_field_set() {
    let k = FmuKind::Vehicle;
    let (mut i, log) = inst(k);
    assert_eq!(i.set_integer(&[vr(k, "model")], &[1]), Status::Ok);
    assert_eq!(i.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    // a light car: its default force limits are too large a deceleration for it, until set
    set(&mut i, "bicycle.m", 100.0);
    let mut m = [0.0];
    assert_eq!(i.get_real(&[vr(k, "bicycle.m")], &mut m), Status::Ok, "{:?}", messages(&log));
    assert_eq!(m[0], 100.0);
    // its own error is refused although fx_min's comes first
    assert_eq!(i.set_real(&[vr(k, "bicycle.fx_max")], &[1e6]), Status::Error);
    let msgs = messages(&log);
    assert!(
        msgs.iter().any(|(_, m)| m.contains("bicycle.fx_max / m") && m.contains("10000")),
        "{msgs:?}"
    );
    // the refusal ends the instance (fmi2Error); a fresh one completes the combination
    let (mut i, log) = inst(k);
    assert_eq!(i.set_integer(&[vr(k, "model")], &[1]), Status::Ok);
    assert_eq!(i.setup_experiment(None, 0.0, None), Status::Ok);
    assert_eq!(i.enter_initialization_mode(), Status::Ok);
    set(&mut i, "bicycle.m", 100.0);
    assert_eq!(i.get_real(&[vr(k, "bicycle.m")], &mut m), Status::Ok);
    set(&mut i, "bicycle.fx_min", -1000.0);
    set(&mut i, "bicycle.fx_max", 400.0);
    assert_eq!(i.exit_initialization_mode(), Status::Ok, "{:?}", messages(&log));
    // an output read in Initialization Mode builds the model
    let mut x = [f64::NAN];
    assert_eq!(i.get_real(&[vr(k, "x.X")], &mut x), Status::Ok);
    assert!(x[0].is_finite());
}

/// A communication step other than T is taken as one MPC step, with a warning: the step
/// returns fmi2Warning (the first time, when the warning is logged), then fmi2Ok.
#[test]
fn a_communication_step_other_than_t_returns_a_warning() {
    let mut i = case_i_controller();
    init(&mut i);
    assert_eq!(i.do_step(0.0, 0.1, true), Status::Warning);
    assert_eq!(i.do_step(0.1, 0.1, true), Status::Ok);
    let mut j = case_i_controller();
    init(&mut j);
    assert_eq!(j.do_step(0.0, 0.05, true), Status::Ok);
}
