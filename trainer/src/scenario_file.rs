//! Scenarios at the edge: the one place a scenario is read from TOML (a
//! file, a manifest, a job, a recording) and written back, and the lookup
//! of `--scenario` among the core's presets. In a file every field but the
//! team sizes and the evaders' kind is optional and defaults to the core's
//! values; unknown fields are errors, and so is any value the core rejects,
//! naming the field. Past this module a scenario travels as the checked
//! [`Scenario`] with its name.

use anyhow::{Context, Result, bail};
use corral_core::{
    EvaderKind, MAX_OBSTACLES, Obstacle, PRESETS, Preset, Scenario, ScenarioParams, Vec2,
};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// An obstacle as a scenario file writes it.
#[derive(Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields, rename_all = "lowercase")]
enum ObstacleField {
    Circle { center: [f32; 2], radius: f32 },
    Polygon(Vec<[f32; 2]>),
}

impl ObstacleField {
    fn of(o: &Obstacle) -> Self {
        match o {
            Obstacle::Circle(c) => Self::Circle {
                center: c.center.into(),
                radius: c.radius,
            },
            Obstacle::Polygon(p) => {
                Self::Polygon(p.vertices().iter().map(|v| (*v).into()).collect())
            }
        }
    }

    fn obstacle(&self) -> Result<Obstacle, corral_core::GeometryError> {
        match self {
            Self::Circle { center, radius } => Obstacle::circle(Vec2::from(*center), *radius),
            Self::Polygon(v) => {
                Obstacle::polygon(&v.iter().map(|p| Vec2::from(*p)).collect::<Vec<_>>())
            }
        }
    }
}

/// A checked scenario with its name: what runs, manifests and recordings
/// carry.
#[derive(Clone, Debug, PartialEq)]
pub struct NamedScenario {
    /// Preset name or file stem.
    pub name: String,
    /// The checked scenario.
    pub scenario: Scenario,
}

/// A scenario file's fields in the order the reference lists them.
#[derive(Serialize)]
struct Written<'a> {
    name: &'a str,
    #[serde(flatten)]
    params: &'a ScenarioParams,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    obstacles: Vec<ObstacleField>,
}

impl NamedScenario {
    /// The scenario as a scenario file: read back by [`parse`], it is the
    /// same game (every float is written as the shortest decimal that reads
    /// back to the same f32).
    pub fn to_toml(&self) -> Result<String> {
        let doc = Written {
            name: &self.name,
            params: self.scenario.params(),
            obstacles: self
                .scenario
                .obstacles()
                .iter()
                .map(ObstacleField::of)
                .collect(),
        };
        toml::to_string(&doc).context("writing the scenario as TOML")
    }
}

/// A scenario file as read: its name, its obstacles and the values of
/// [`ScenarioParams`], which the core's `serde` reads (and defaults).
struct Document {
    name: Option<String>,
    obstacles: Vec<ObstacleField>,
    params: toml::Table,
}

/// Every key a scenario file may hold: `name`, `obstacles` and the fields
/// of [`ScenarioParams`] as its derived `Deserialize` lists them.
fn keys() -> &'static [&'static str] {
    static KEYS: std::sync::OnceLock<&'static [&'static str]> = std::sync::OnceLock::new();
    KEYS.get_or_init(|| {
        let mut fields: &'static [&'static str] = &[];
        // Fails on purpose once the field names are read.
        let _ = ScenarioParams::deserialize(FieldNames(&mut fields));
        let all: Vec<&'static str> = ["name", "obstacles"]
            .into_iter()
            .chain(fields.iter().copied())
            .collect();
        Box::leak(all.into_boxed_slice())
    })
}

/// A deserializer that only learns the field names a struct asks for.
struct FieldNames<'a>(&'a mut &'static [&'static str]);

impl<'de> serde::Deserializer<'de> for FieldNames<'_> {
    type Error = serde::de::value::Error;

    fn deserialize_struct<V: serde::de::Visitor<'de>>(
        self,
        _: &'static str,
        fields: &'static [&'static str],
        _: V,
    ) -> Result<V::Value, Self::Error> {
        *self.0 = fields;
        Err(serde::de::Error::custom("field names only"))
    }

    fn deserialize_any<V: serde::de::Visitor<'de>>(self, _: V) -> Result<V::Value, Self::Error> {
        Err(serde::de::Error::custom("field names only"))
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf
        option unit unit_struct newtype_struct seq tuple tuple_struct map enum identifier
        ignored_any
    }
}

/// A key of a scenario file, refused while it is read when unknown, so the
/// error points at it in the file.
struct Key(String);

impl<'de> Deserialize<'de> for Key {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let key = String::deserialize(d)?;
        if keys().contains(&key.as_str()) {
            Ok(Self(key))
        } else {
            Err(serde::de::Error::unknown_field(&key, keys()))
        }
    }
}

impl<'de> Deserialize<'de> for Document {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visitor;
        impl<'de> serde::de::Visitor<'de> for Visitor {
            type Value = Document;

            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a scenario table")
            }

            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> Result<Document, A::Error> {
                let mut doc = Document {
                    name: None,
                    obstacles: Vec::new(),
                    params: toml::Table::new(),
                };
                while let Some(Key(key)) = map.next_key()? {
                    match key.as_str() {
                        "name" => doc.name = Some(map.next_value()?),
                        "obstacles" => doc.obstacles = map.next_value()?,
                        _ => {
                            let value: toml::Value = map.next_value()?;
                            doc.params.insert(key, value);
                        }
                    }
                }
                Ok(doc)
            }
        }
        d.deserialize_map(Visitor)
    }
}

/// Parses scenario TOML; `origin` names the text in errors. The one place a
/// scenario is read from text.
pub fn parse(text: &str, origin: &str) -> Result<NamedScenario> {
    let doc: Document =
        toml::from_str(text).with_context(|| format!("reading scenario {origin}"))?;
    let (name, fields) = (
        doc.name.unwrap_or_else(|| origin.to_string()),
        doc.obstacles,
    );
    let params = ScenarioParams::deserialize(toml::Value::Table(doc.params))
        .with_context(|| format!("scenario {origin}"))?;
    if fields.len() > MAX_OBSTACLES {
        bail!(
            "scenario {origin}: field `obstacles`: at most {MAX_OBSTACLES} obstacles are supported"
        );
    }
    let obstacles = fields
        .iter()
        .enumerate()
        .map(|(i, o)| {
            o.obstacle()
                .map_err(|e| anyhow::anyhow!("scenario {origin}: field `obstacles[{i}]`: {e}"))
        })
        .collect::<Result<Vec<_>>>()?;
    let scenario = Scenario::new(&params, &obstacles)
        .map_err(|e| anyhow::anyhow!("scenario {origin}: {e}"))?;
    Ok(NamedScenario { name, scenario })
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
    if let Some(preset) = corral_core::preset(&preset_name) {
        return match evader {
            // A full preset name with another evader: the same game, that evader.
            Some(e) if e != preset.params.evader => with_evader(preset, e),
            _ => from_preset(preset, preset.params, preset.name.to_string()),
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
    let names: Vec<&str> = PRESETS.iter().map(|p| p.name).collect();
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

/// `preset` with `params` (its own, or with another evader) under `name`.
fn from_preset(preset: &Preset, params: ScenarioParams, name: String) -> Result<NamedScenario> {
    let preset = Preset { params, ..*preset };
    let scenario = preset
        .scenario()
        .map_err(|e| anyhow::anyhow!("preset {}: {e}", preset.name))?;
    Ok(NamedScenario { name, scenario })
}

/// `preset` with its evader strategy replaced by `evader`, named for both.
fn with_evader(preset: &Preset, evader: EvaderKind) -> Result<NamedScenario> {
    let params = ScenarioParams {
        evader,
        ..preset.params
    };
    from_preset(preset, params, format!("{}-{}", preset.name, evader.name()))
}
