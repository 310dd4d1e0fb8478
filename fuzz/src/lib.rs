//! What the fuzz targets share: sealing mutated actor files and partitions
//! so they get past their checksums, driving an accepted actor through every
//! inference path, the sampled game states reward programs run on, and a
//! structure-aware generator of Rhai reward programs.

use arbitrary::{Result, Unstructured};
use corral_core::{Actor, Scenario, ScenarioParams, crc32};
use corral_trainer::reward::program::{ProgramState, sample_states};
use std::fmt::Write;
use std::sync::OnceLock;

/// Writes the CRC-32 of every byte before the last four into the last four,
/// as an actor file's writer does: a mutated file then fails on what it
/// says, not on its checksum.
pub fn seal_actor(blob: &mut [u8]) {
    if let Some(body) = blob.len().checked_sub(4) {
        let crc = crc32(&blob[..body]);
        blob[body..].copy_from_slice(&crc.to_le_bytes());
    }
}

/// Writes a partition header's CRC-32 (of header bytes 0..12, then the
/// actor after the 16-byte header) into bytes 12..16.
pub fn seal_partition(image: &mut [u8]) {
    if image.len() >= 16 {
        let crc = corral_core::crc32(&[&image[..12], &image[16..]].concat());
        image[12..16].copy_from_slice(&crc.to_le_bytes());
    }
}

/// Runs an accepted actor on observations of every kind (finite, extreme,
/// NaN, infinite), with scratch of its size and one cell short, and checks
/// it against the game it names: none of it may panic, overflow or read out
/// of bounds, whatever the file held.
pub fn exercise_actor(actor: &Actor<'_>) {
    let _ = (actor.meta(), actor.format_version(), actor.weight_type());
    for k in 0..=actor.layer_count() {
        let _ = actor.layer(k);
    }
    let (n, m) = (actor.observation_len(), actor.scratch_len());
    let mut scratch = vec![0.0f32; m];
    for fill in [
        0.0,
        0.5,
        -1.0,
        3.0e38,
        f32::MIN_POSITIVE,
        f32::NAN,
        f32::INFINITY,
    ] {
        let mut obs = vec![fill; n];
        // Alternate signs so both halves of every activation are reached.
        obs.iter_mut().step_by(2).for_each(|x| *x = -*x);
        let out = actor.forward(&obs, &mut scratch);
        assert_eq!(out.is_ok(), fill.is_finite(), "{out:?}");
        let _ = actor.act(&obs, &mut scratch);
        if m > 0 {
            assert!(actor.forward(&obs, &mut scratch[..m - 1]).is_err());
        }
        if n > 0 {
            assert!(actor.forward(&obs[..n - 1], &mut scratch).is_err());
        }
    }
    let params: ScenarioParams = actor.meta().scenario_params();
    if let Ok(scenario) = Scenario::<f32>::new(&params, &[]) {
        let _ = actor.check_game(&scenario);
    }
}

/// States of the 3v1 greedy game (two episodes, seed 0) that the reward
/// targets run programs on: a few, so a run stays fast.
pub fn reward_states() -> &'static [ProgramState] {
    static STATES: OnceLock<Vec<ProgramState>> = OnceLock::new();
    STATES.get_or_init(|| {
        let p = ScenarioParams::new(3, 1, corral_core::EvaderKind::Greedy);
        let scenario = Scenario::new(&p, &[]).expect("the 3v1 preset is valid");
        let all = sample_states(&scenario, 2, 0).expect("the 3v1 preset plays");
        // The first state, one mid-episode and the last: captures, walls
        // and the episode's end are all in there.
        vec![
            all[0].clone(),
            all[all.len() / 2].clone(),
            all[all.len() - 1].clone(),
        ]
    })
}

/// The state's number-valued fields and its functions of a pursuer, of an
/// evader, and of both (api.md's table).
const FIELDS: &[&str] = &[
    "n_pursuers",
    "n_evaders",
    "n_obstacles",
    "step",
    "step_limit",
    "dt",
    "capture_radius",
    "arena_width",
    "arena_height",
    "pursuer_speed",
    "evader_speed",
    "captures_now",
];
const OF_PURSUER: &[&str] = &[
    "pursuer",
    "prev_pursuer",
    "pursuer_velocity",
    "pursuer_heading",
    "action",
    "hit_wall",
    "hit_obstacle",
    "teammate_contact",
    "obstacle_distance",
];
const OF_EVADER: &[&str] = &[
    "evader",
    "prev_evader",
    "evader_velocity",
    "evader_heading",
    "captured",
    "captured_now",
    "closings",
    "angles_around",
    "pair_gaps",
    "apollonius_area",
];
const OF_PAIR: &[&str] = &["distance", "prev_distance", "closing", "angle_around"];
const MATHS: &[&str] = &[
    "sin",
    "cos",
    "exp",
    "sqrt",
    "abs",
    "ln",
    "floor",
    "wrap_angle",
    "length",
];
const BINARY: &[&str] = &["+", "-", "*", "/", "%", "**", "<", ">", "==", "&&", "||"];
const NUMBERS: &[&str] = &[
    "0.0",
    "1.0",
    "-1.0",
    "0.5",
    "1e308",
    "-1e308",
    "1e-308",
    "3",
    "0",
    "-7",
    "9223372036854775807",
];

/// A reward program built from the fuzzer's bytes by the grammar of the
/// programs designers write: optional helpers, `let` bindings, `if`, bounded
/// `for` loops, arrays built with `push`, and a map of named components, each
/// a number or a per-pursuer array. Most outputs compile, so the fuzzer
/// spends its time in the sandbox and the contract check, not the parser.
pub fn rhai_program(u: &mut Unstructured<'_>) -> Result<String> {
    let mut g = Gen {
        u,
        vars: 0,
        out: String::new(),
    };
    if g.u.ratio(1, 3)? {
        g.out.push_str("fn helper(s, i) {\n");
        g.block(1, 2)?;
        let e = g.expr(2)?;
        let _ = writeln!(g.out, "  {e}\n}}");
        g.vars = 0;
    }
    g.out.push_str("fn reward(s) {\n");
    g.block(1, 3)?;
    g.out.push_str("  #{");
    for k in 0..g.u.int_in_range(0..=3)? {
        let value = if g.u.ratio(1, 3)? {
            let v = g.array()?;
            format!("v{v}")
        } else {
            g.expr(3)?
        };
        let _ = write!(g.out, "{}c{k}: {value}", if k > 0 { ", " } else { " " });
    }
    g.out.push_str(" }\n}\n");
    Ok(g.out)
}

struct Gen<'a, 'b> {
    u: &'a mut Unstructured<'b>,
    vars: usize,
    out: String,
}

impl Gen<'_, '_> {
    fn pick(&mut self, from: &[&str]) -> Result<String> {
        Ok((*self.u.choose(from)?).to_string())
    }

    fn block(&mut self, indent: usize, depth: u32) -> Result<()> {
        for _ in 0..self.u.int_in_range(0..=4)? {
            self.statement(indent, depth)?;
        }
        Ok(())
    }

    fn statement(&mut self, indent: usize, depth: u32) -> Result<()> {
        let pad = "  ".repeat(indent);
        match self.u.int_in_range(0..=4)? {
            0 | 1 => {
                let e = self.expr(3)?;
                let _ = writeln!(self.out, "{pad}let v{} = {e};", self.vars);
                self.vars += 1;
            }
            2 if depth > 0 => {
                let c = self.expr(2)?;
                let _ = writeln!(self.out, "{pad}if {c} {{");
                self.block(indent + 1, depth - 1)?;
                let _ = writeln!(self.out, "{pad}}}");
            }
            3 if depth > 0 => {
                let bound = self.pick(&["s.n_pursuers", "s.n_evaders", "3", "100", "100000"])?;
                let _ = writeln!(self.out, "{pad}for i in 0..{bound} {{");
                self.block(indent + 1, depth - 1)?;
                let _ = writeln!(self.out, "{pad}}}");
            }
            _ => {
                if self.vars > 0 {
                    let v = self.u.choose_index(self.vars)?;
                    let e = self.expr(2)?;
                    let _ = writeln!(self.out, "{pad}v{v} += {e};");
                }
            }
        }
        Ok(())
    }

    /// A per-pursuer array bound to a new variable; returns its number.
    fn array(&mut self) -> Result<usize> {
        let v = self.vars;
        self.vars += 1;
        let e = self.expr(2)?;
        let _ = writeln!(
            self.out,
            "  let v{v} = [];\n  for i in 0..s.n_pursuers {{ v{v}.push({e}); }}"
        );
        Ok(v)
    }

    fn index(&mut self, of: &str) -> Result<String> {
        self.pick(&["0", "1", "i", "-1", "s.n_pursuers", of])
    }

    fn expr(&mut self, depth: u32) -> Result<String> {
        let leaf = depth == 0 || self.u.ratio(1, 3)?;
        let choice = if leaf {
            self.u.int_in_range(0..=3)?
        } else {
            self.u.int_in_range(4..=8)?
        };
        Ok(match choice {
            0 => self.pick(NUMBERS)?,
            1 => format!("s.{}", self.pick(FIELDS)?),
            2 if self.vars > 0 => format!("v{}", self.u.choose_index(self.vars)?),
            2 | 3 => {
                let (f, i) = (self.pick(OF_PAIR)?, self.index("0")?);
                let j = self.index("s.n_evaders")?;
                format!("s.{f}({i}, {j})")
            }
            4 => {
                let (f, i) = (self.pick(OF_PURSUER)?, self.index("s.n_pursuers")?);
                let tail = self.pick(&["", ".x", ".y", ".length()"])?;
                format!("s.{f}({i}){tail}")
            }
            5 => {
                let (f, j) = (self.pick(OF_EVADER)?, self.index("s.n_evaders")?);
                let tail = self.pick(&["", "[0]", ".len()", ".x"])?;
                format!("s.{f}({j}){tail}")
            }
            6 => {
                let (a, op, b) = (
                    self.expr(depth - 1)?,
                    self.pick(BINARY)?,
                    self.expr(depth - 1)?,
                );
                format!("({a} {op} {b})")
            }
            7 => format!("{}({})", self.pick(MATHS)?, self.expr(depth - 1)?),
            _ => {
                let (c, a, b) = (
                    self.expr(depth - 1)?,
                    self.expr(depth - 1)?,
                    self.expr(depth - 1)?,
                );
                format!("if {c} {{ {a} }} else {{ {b} }}")
            }
        })
    }
}
