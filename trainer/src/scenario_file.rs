//! Scenario files (TOML) and the shipped presets. Every field is optional
//! and defaults to the core's values; unknown fields are errors, and so is any
//! value the core rejects, naming the field.

use anyhow::{Context, Result, bail};
use corral_core::{EvaderKind, Obstacle, Placement, Scenario, ScenarioParams, Vec2};
use serde::Deserialize;
use std::path::Path;

/// The presets shipped with Corral, by name.
pub const PRESETS: [(&str, &str); 6] = [
    ("3v1-greedy", include_str!("../scenarios/3v1-greedy.toml")),
    (
        "3v1-nonlinear",
        include_str!("../scenarios/3v1-nonlinear.toml"),
    ),
    ("4v2-greedy", include_str!("../scenarios/4v2-greedy.toml")),
    (
        "4v2-nonlinear",
        include_str!("../scenarios/4v2-nonlinear.toml"),
    ),
    (
        "4v2-obstacles",
        include_str!("../scenarios/4v2-obstacles.toml"),
    ),
    (
        "4v2-corridors",
        include_str!("../scenarios/4v2-corridors.toml"),
    ),
];

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CircleField {
    center: [f32; 2],
    radius: f32,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "lowercase")]
enum ObstacleField {
    Circle(CircleField),
    Polygon(Vec<[f32; 2]>),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    name: Option<String>,
    pursuers: usize,
    evaders: usize,
    evader: EvaderKind,
    arena_width: Option<f32>,
    arena_height: Option<f32>,
    pursuer_speed: Option<f32>,
    evader_speed: Option<f32>,
    dt: Option<f32>,
    capture_radius: Option<f32>,
    step_limit: Option<usize>,
    min_separation: Option<f32>,
    min_start_distance: Option<f32>,
    agent_radius: Option<f32>,
    placement: Option<Placement>,
    #[serde(default)]
    obstacles: Vec<ObstacleField>,
}

/// A scenario with the name and text it was loaded from (recorded in runs).
#[derive(Clone, Debug)]
pub struct NamedScenario {
    /// Preset name or file stem.
    pub name: String,
    /// The TOML text.
    pub source: String,
    /// The validated scenario.
    pub scenario: Scenario,
}

/// Parses scenario TOML; `origin` names the text in errors.
pub fn parse(text: &str, origin: &str) -> Result<NamedScenario> {
    let file: ScenarioFile =
        toml::from_str(text).with_context(|| format!("reading scenario {origin}"))?;
    let mut p = ScenarioParams::new(file.pursuers, file.evaders, file.evader);
    macro_rules! take {
        ($($f:ident),*) => { $(if let Some(v) = file.$f { p.$f = v; })* };
    }
    take!(
        arena_width,
        arena_height,
        pursuer_speed,
        evader_speed,
        dt,
        capture_radius,
        step_limit,
        min_separation,
        min_start_distance,
        agent_radius
    );
    p.placement = file.placement.unwrap_or(Placement::Uniform);
    let mut obstacles = Vec::with_capacity(file.obstacles.len());
    for (i, o) in file.obstacles.iter().enumerate() {
        let built = match o {
            ObstacleField::Circle(c) => Obstacle::circle(Vec2::from(c.center), c.radius),
            ObstacleField::Polygon(v) => {
                Obstacle::polygon(&v.iter().map(|p| Vec2::from(*p)).collect::<Vec<_>>())
            }
        };
        obstacles.push(
            built.map_err(|e| anyhow::anyhow!("scenario {origin}: field `obstacles[{i}]`: {e}"))?,
        );
    }
    let scenario =
        Scenario::new(&p, &obstacles).map_err(|e| anyhow::anyhow!("scenario {origin}: {e}"))?;
    let name = file.name.unwrap_or_else(|| origin.to_string());
    Ok(NamedScenario {
        name,
        source: text.to_string(),
        scenario,
    })
}

/// A preset by name (`3v1-greedy`), the short form `3v1` with `evader`
/// (greedy when none is given), or a path to a TOML file: how the commands'
/// `--scenario` and `--evader` become a scenario.
pub fn load(spec: &str, evader: Option<EvaderKind>) -> Result<NamedScenario> {
    let evader = evader.or_else(|| default_evader(spec));
    let preset_name = match evader {
        Some(e) if is_short(spec) => format!("{spec}-{}", e.name()),
        _ => spec.to_string(),
    };
    if let Some((_, text)) = PRESETS.iter().find(|(n, _)| *n == preset_name) {
        let named = parse(text, &preset_name)?;
        return match evader {
            // A full preset name with another evader: the same game, that evader.
            Some(e) if e != named.scenario.params().evader => with_evader(text, &preset_name, e),
            _ => Ok(named),
        };
    }
    let path = Path::new(spec);
    if path.extension().is_some_and(|e| e == "toml") {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("reading scenario file {}", path.display()))?;
        let mut named = parse(&text, &path.display().to_string())?;
        if let Some(e) = evader
            && named.scenario.params().evader != e
        {
            bail!(
                "scenario file {} sets another evader than --evader {}",
                path.display(),
                e.name()
            );
        }
        named.name = path
            .file_stem()
            .map_or(named.name, |s| s.to_string_lossy().into_owned());
        return Ok(named);
    }
    let names: Vec<&str> = PRESETS.iter().map(|(n, _)| *n).collect();
    bail!(
        "unknown scenario `{preset_name}`: use a TOML file or one of {}",
        names.join(", ")
    )
}

/// The evader a spec plays when none is given: greedy for a short preset
/// name (`3v1`), none for full preset names and files, which set their own.
#[must_use]
pub fn default_evader(spec: &str) -> Option<EvaderKind> {
    is_short(spec).then_some(EvaderKind::Greedy)
}

/// A short preset name names no evader: neither a full preset name
/// (`3v1-greedy`) nor a TOML file.
fn is_short(spec: &str) -> bool {
    !spec.contains('-') && !spec.ends_with(".toml")
}

/// The strategy a name in a preset, file or config names.
pub fn parse_evader(name: &str) -> Result<EvaderKind> {
    EvaderKind::from_name(name)
        .with_context(|| format!("unknown evader strategy `{name}`: use greedy or nonlinear"))
}

/// Preset `name` with its evader strategy replaced by `evader`, recorded as
/// the TOML that was played.
fn with_evader(text: &str, name: &str, evader: EvaderKind) -> Result<NamedScenario> {
    let evader = evader.name();
    let mut table: toml::Table = toml::from_str(text).with_context(|| format!("preset {name}"))?;
    let renamed = format!("{name}-{evader}");
    table.insert("evader".into(), evader.into());
    table.insert("name".into(), renamed.clone().into());
    let source = format!(
        "# The {name} preset with {evader} evaders.\n{}",
        toml::to_string(&table)?
    );
    parse(&source, &renamed)
}
