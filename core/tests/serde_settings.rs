//! The `serde` spelling of the settings a host keeps in its scenario files
//! and manifests (the `serde` feature): the same TOML as the host's files.

use corral_core::{
    Activation, Assignment, EvaderKind, MAX_PURSUERS, Placement, ScenarioParams, WeightType,
};
use serde::{Deserialize, Serialize};

/// One value under a key: TOML documents are tables.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
struct One<T> {
    v: T,
}

fn read<T: for<'de> Deserialize<'de>>(value: &str) -> Result<T, toml::de::Error> {
    toml::from_str::<One<T>>(&format!("v = {value}")).map(|o| o.v)
}

fn round_trip<T: Serialize + for<'de> Deserialize<'de> + PartialEq + std::fmt::Debug>(v: T) {
    let text = toml::to_string(&One { v: &v }).unwrap();
    assert_eq!(toml::from_str::<One<T>>(&text).unwrap().v, v, "{text}");
}

#[test]
fn enums_have_lowercase_names() {
    assert_eq!(
        read::<EvaderKind>("\"greedy\"").unwrap(),
        EvaderKind::Greedy
    );
    assert_eq!(
        read::<EvaderKind>("\"nonlinear\"").unwrap(),
        EvaderKind::Nonlinear
    );
    assert!(read::<EvaderKind>("\"Greedy\"").is_err());
    assert_eq!(
        read::<Placement>("\"uniform\"").unwrap(),
        Placement::Uniform
    );
    for (a, name) in [
        (Activation::Identity, "identity"),
        (Activation::Relu, "relu"),
        (Activation::Tanh, "tanh"),
    ] {
        assert_eq!(read::<Activation>(&format!("\"{name}\"")).unwrap(), a);
    }
    assert_eq!(read::<WeightType>("\"f32\"").unwrap(), WeightType::F32);
    assert_eq!(read::<WeightType>("\"int8\"").unwrap(), WeightType::Int8);
    assert_eq!(
        read::<Assignment>("\"nearest\"").unwrap(),
        Assignment::Nearest
    );
    assert_eq!(
        read::<Assignment>("{ fixed = [1, 0, 0, 0, 0, 0, 0, 0] }").unwrap(),
        Assignment::Fixed([1, 0, 0, 0, 0, 0, 0, 0])
    );
}

#[test]
fn the_ring_reads_as_in_the_hosts_scenario_files() {
    let ring = "{ ring = { evader_half_width = 0.3, pursuer_band = 0.2 } }";
    assert_eq!(
        read::<Placement>(ring).unwrap(),
        Placement::Ring {
            evader_half_width: 0.3,
            pursuer_band: 0.2,
        }
    );
    let extra = "{ ring = { evader_half_width = 0.3, pursuer_band = 0.2, band = 1.0 } }";
    assert!(read::<Placement>(extra).is_err());
    assert!(read::<Placement>("{ ring = { evader_half_width = 0.3 } }").is_err());
}

#[test]
fn settings_round_trip() {
    for kind in [EvaderKind::Greedy, EvaderKind::Nonlinear] {
        round_trip(kind);
    }
    round_trip(Placement::Uniform);
    round_trip(Placement::Ring {
        evader_half_width: 0.3,
        pursuer_band: 0.2,
    });
    for a in [Activation::Identity, Activation::Relu, Activation::Tanh] {
        round_trip(a);
    }
    round_trip(WeightType::F32);
    round_trip(WeightType::Int8);
    round_trip(Assignment::Nearest);
    round_trip(Assignment::Fixed([3; MAX_PURSUERS]));
    let mut p = ScenarioParams::new(4, 2, EvaderKind::Nonlinear);
    p.dt = 0.05;
    p.placement = Placement::Ring {
        evader_half_width: 0.3,
        pursuer_band: 0.2,
    };
    round_trip(p);
}

#[test]
fn scenario_params_read_with_every_field_no_other_and_defaults() {
    // Values of no preset, so that every field is read, not defaulted; as
    // an inline table, the form of a scenario nested in a host's file.
    let fields = [
        "pursuers = 4",
        "evaders = 2",
        "evader = \"nonlinear\"",
        "arena_width = 3.0",
        "arena_height = 2.5",
        "pursuer_speed = 0.6",
        "evader_speed = 0.4",
        "dt = 0.05",
        "capture_radius = 0.12",
        "step_limit = 60",
        "min_separation = 0.25",
        "min_start_distance = 0.3",
        "agent_radius = 0.02",
        "placement = { ring = { evader_half_width = 0.4, pursuer_band = 0.15 } }",
    ];
    let table = |fields: &[&str]| format!("{{ {} }}", fields.join(", "));
    let want = ScenarioParams {
        pursuers: 4,
        evaders: 2,
        evader: EvaderKind::Nonlinear,
        arena_width: 3.0,
        arena_height: 2.5,
        pursuer_speed: 0.6,
        evader_speed: 0.4,
        dt: 0.05,
        capture_radius: 0.12,
        step_limit: 60,
        min_separation: 0.25,
        min_start_distance: 0.3,
        agent_radius: 0.02,
        placement: Placement::Ring {
            evader_half_width: 0.4,
            pursuer_band: 0.15,
        },
    };
    assert_eq!(read::<ScenarioParams>(&table(&fields)).unwrap(), want);
    let unknown = [&fields[..], &["name = \"3v1-greedy\""]].concat();
    assert!(read::<ScenarioParams>(&table(&unknown)).is_err());
    // Left out, a value is the core's default; the team sizes and the
    // evaders' kind have none.
    let without = |field: &str| -> Vec<&str> {
        fields
            .into_iter()
            .filter(|f| !f.starts_with(field))
            .collect()
    };
    let defaults = ScenarioParams::new(4, 2, EvaderKind::Nonlinear);
    assert_eq!(
        read::<ScenarioParams>(&table(&without("dt ="))).unwrap(),
        ScenarioParams {
            dt: defaults.dt,
            ..want
        }
    );
    assert_eq!(
        read::<ScenarioParams>(&table(&without("placement ="))).unwrap(),
        ScenarioParams {
            placement: Placement::Uniform,
            ..want
        }
    );
    for required in ["pursuers =", "evaders =", "evader ="] {
        let e = read::<ScenarioParams>(&table(&without(required))).unwrap_err();
        assert!(
            e.to_string().contains(required.trim_end_matches(" =")),
            "{e}"
        );
    }
}
