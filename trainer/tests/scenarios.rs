//! Scenario files: presets load, and every bad file names what is wrong.

use corral_core::EvaderKind;
use corral_trainer::scenario_file::{PRESETS, load, parse, parse_evader};

#[test]
fn every_preset_loads() {
    for (name, _) in PRESETS {
        let s = load(name, None).unwrap();
        assert_eq!(s.name, name);
    }
    assert_eq!(
        load("3v1", Some(EvaderKind::Nonlinear)).unwrap().name,
        "3v1-nonlinear"
    );
    let swapped = load("4v2-obstacles", Some(EvaderKind::Nonlinear)).unwrap();
    assert_eq!(swapped.name, "4v2-obstacles-nonlinear");
    assert_eq!(swapped.scenario.params().evader, EvaderKind::Nonlinear);
    assert_eq!(swapped.scenario.obstacles().len(), 4);
    assert_eq!(
        parse(&swapped.source, "again").unwrap().scenario,
        swapped.scenario
    );
    assert!(format!("{:#}", parse_evader("sneaky").unwrap_err()).contains("sneaky"));
    // A short name alone plays greedy evaders.
    assert_eq!(load("3v1", None).unwrap().name, "3v1-greedy");
    assert_eq!(
        load("4v2-obstacles", None)
            .unwrap()
            .scenario
            .obstacles()
            .len(),
        4
    );
}

fn error(text: &str) -> String {
    format!("{:#}", parse(text, "test.toml").unwrap_err())
}

#[test]
fn bad_files_name_the_field() {
    let base = "pursuers = 3\nevaders = 1\nevader = \"greedy\"\n";
    assert!(error(&format!("{base}speed = 2.0\n")).contains("speed"));
    assert!(error(&format!("{base}capture_radius = 5.0\n")).contains("`capture_radius`"));
    assert!(error("pursuers = 3\nevaders = 1\nevader = \"sneaky\"\n").contains("sneaky"));
    assert!(error("evaders = 1\nevader = \"greedy\"\n").contains("pursuers"));
    assert!(error(&format!("{base}step_limit = \"fifty\"\n")).contains("step_limit"));
    let bowtie = "[[obstacles]]\npolygon = [[0.0, 0.0], [0.5, 0.5], [0.5, 0.0], [0.0, 0.5]]\n";
    assert!(error(&format!("{base}{bowtie}")).contains("`obstacles[0]`"));
    assert!(error("pursuers = 3\nevaders = [").contains("test.toml"));
    assert!(
        format!("{:#}", load("5v5", Some(EvaderKind::Greedy)).unwrap_err())
            .contains("unknown scenario")
    );
}
