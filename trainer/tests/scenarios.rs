//! Scenario files: presets load, a scenario written out reads back as the
//! same game, and every bad file names what is wrong.

use corral_core::{EvaderKind, PRESETS, Placement};
use corral_trainer::scenario_file::{load, parse, parse_evader};

#[test]
fn every_preset_loads_and_reads_back_from_its_toml() {
    for preset in PRESETS {
        let s = load(preset.name, None).unwrap();
        assert_eq!(s.name, preset.name);
        assert_eq!(*s.scenario.params(), preset.params);
        assert_eq!(s.scenario.obstacles().len(), preset.obstacles.len());
        assert_eq!(parse(&s.to_toml().unwrap(), "again").unwrap(), s);
    }
    // Written out, values keep their shortest form.
    let text = load("3v1", None).unwrap().to_toml().unwrap();
    assert!(text.contains("evader_speed = 0.35\n"), "{text}");
    assert!(text.contains("name = \"3v1-greedy\""), "{text}");
    assert_eq!(
        load("3v1", Some(EvaderKind::Nonlinear)).unwrap().name,
        "3v1-nonlinear"
    );
    let swapped = load("4v2-obstacles", Some(EvaderKind::Nonlinear)).unwrap();
    assert_eq!(swapped.name, "4v2-obstacles-nonlinear");
    assert_eq!(swapped.scenario.params().evader, EvaderKind::Nonlinear);
    assert_eq!(swapped.scenario.obstacles().len(), 4);
    assert_eq!(
        parse(&swapped.to_toml().unwrap(), "again").unwrap(),
        swapped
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
    // Positions in the file: the misspelt key, the malformed obstacle.
    assert!(error(&format!("{base}speed = 2.0\n")).contains("line 4"));
    assert!(error(&format!("{base}name = 3\n")).contains("line 4"));
    let short = "[[obstacles]]\ncircle = { center = [0.0], radius = 0.2 }\n";
    assert!(error(&format!("{base}{short}")).contains("line 5"));
    assert!(error(&format!("{base}[[obstacles]]\nsquare = 1.0\n")).contains("`square`"));
    assert!(
        format!("{:#}", load("5v5", Some(EvaderKind::Greedy)).unwrap_err())
            .contains("unknown scenario")
    );
}

#[test]
fn a_file_may_leave_out_every_default() {
    let s = parse(
        "pursuers = 2\nevaders = 1\nevader = \"nonlinear\"\n",
        "short.toml",
    )
    .unwrap();
    assert_eq!(s.name, "short.toml");
    let p = s.scenario.params();
    assert_eq!((p.step_limit, p.placement), (50, Placement::Uniform));
    assert_eq!(p.evader, EvaderKind::Nonlinear);
}
