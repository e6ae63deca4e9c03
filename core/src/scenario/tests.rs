use super::*;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

#[test]
fn shipped_case_i_loads_with_the_papers_states() {
    let cases = load(&repo().join("networks/highway-3lane/case-i.toml")).expect("case-i.toml loads");
    assert_eq!(cases.len(), 1);
    let c = &cases[0];
    assert_eq!(c.file.ego.state, [7.0, 5.4, 0.0, 25.0]);
    assert_eq!(c.file.obstacles[0].state, [9.0, 9.0, 0.0, 25.0]);
    assert!((c.file.obstacles[0].inputs[0] + std::f64::consts::FRAC_PI_2).abs() < 1e-15);
    assert_eq!(c.mpc_settings().charges.q_driver, 3.0);
    assert_eq!(c.clone().with_protection(Protection::Off).mpc_settings().charges.q_driver, 0.0);
    assert_eq!(c.road.boundaries.len(), 2);
    let c2 = load(&repo().join("networks/highway-2lane/case-ii.toml")).expect("case-ii.toml loads");
    assert_eq!(c2[0].file.obstacles.len(), 2);
}

fn base() -> String {
    r#"
name = "grid test"
road = "road.toml"
[ego]
state = [0.0, 5.4, 0.0, 20.0]
[[obstacle]]
state = [10.0, 9.0, 0.0, 20.0]
inputs = [-1.0, 0.0]
"#
    .to_string()
}

fn in_3lane(text: &str) -> Result<Vec<Case>, ScenarioError> {
    load_str(text, &repo().join("networks/highway-3lane/inline-test.toml"))
}

#[test]
fn grids_expand_as_products_with_units() {
    let text = base()
        + r#"
[grid]
[[grid.axis]]
field = "ego.state.3"
unit = "mph"
values = [45, 60, 80]
[[grid.axis]]
field = "obstacle.0.state.1"
values = [7.4, 9.0]
"#;
    let cases = in_3lane(&text).expect("grid loads");
    assert_eq!(cases.len(), 6);
    assert!((cases[0].file.ego.state[3] - 45.0 * MPH).abs() < 1e-12);
    assert_eq!(cases[5].file.obstacles[0].state[1], 9.0);
    assert!((cases[5].file.ego.state[3] - 80.0 * MPH).abs() < 1e-12);
    assert_eq!(cases[3].grid_index, Some(3));
    assert_eq!(cases[3].params.len(), 2);
}

#[test]
fn zip_grids_pair_values() {
    let text = base()
        + r#"
[grid]
mode = "zip"
[[grid.axis]]
field = "ego.state.3"
values = [20, 30]
[[grid.axis]]
field = "obstacle.0.state.0"
values = [5, 6]
"#;
    let cases = in_3lane(&text).expect("zip grid");
    assert_eq!(cases.len(), 2);
    assert_eq!(cases[1].file.obstacles[0].state[0], 6.0);
}

#[test]
fn errors_name_the_file_the_field_and_the_value() {
    let e = in_3lane(&base().replace("[ego]", "[ego]\nspeeed = 3")).unwrap_err().to_string();
    assert!(e.contains("inline-test.toml") && e.contains("speeed"), "{e}");
    let e = in_3lane(&base().replace("20.0]\n[[obstacle]]", "-3.0]\n[[obstacle]]"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("ego.state[3]") && e.contains("-3"), "{e}");
    let e = in_3lane(&(base() + "[mpc]\nhorizon = 0\n")).unwrap_err().to_string();
    assert!(e.contains("mpc.horizon") && e.contains('0'), "{e}");
    let e = in_3lane(&base().replace("road.toml", "nope.toml")).unwrap_err().to_string();
    assert!(e.contains("nope.toml"), "{e}");
    let e = in_3lane(&(base() + "[grid]\n[[grid.axis]]\nfield = \"ego.stat.3\"\nvalues = [1]\n"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("ego.stat.3") && e.contains("stat"), "{e}");
    let e = in_3lane(
        &base()
            .replace("model", "x")
            .replace("name = \"grid test\"", "name = \"g\"\nmodel = \"tricycle\""),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("tricycle"), "{e}");
}

#[test]
fn axes_can_set_several_fields_with_offsets_and_factors() {
    let text = base()
        + r#"
[grid]
[[grid.axis]]
field = "ego.state.3"
also = ["obstacle.0.state.3"]
factor = [1.0, 0.5]
unit = "mph"
values = [40, 80]
[[grid.axis]]
field = "obstacle.0.state.0"
offset = [7.0]
values = [-2, 4]
"#;
    let cases = in_3lane(&text).expect("grid");
    assert_eq!(cases.len(), 4);
    let c = &cases[3];
    assert!((c.file.ego.state[3] - 80.0 * MPH).abs() < 1e-12);
    assert!((c.file.obstacles[0].state[3] - 40.0 * MPH).abs() < 1e-12);
    assert_eq!(c.file.obstacles[0].state[0], 11.0);
    let bad = text.replace("offset = [7.0]", "offset = [7.0, 1.0, 2.0]");
    assert!(in_3lane(&bad).unwrap_err().to_string().contains("offset/factor"));
}
