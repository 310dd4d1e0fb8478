//! Reward programs: Rhai scripts that define `fn reward(s)`, run in a
//! sandbox inside every training step. A program returns a map from
//! component name to a number (shared by the team) or an array with one
//! number per pursuer; a pursuer's reward is the sum of its components.
//!
//! The sandbox: no file, network, module import or `eval`; `print` and
//! `debug` go nowhere; limits on operations, call depth, expression depth,
//! string, array and map sizes and CPU time per call; results that are NaN,
//! infinite or larger than [`MAX_MAGNITUDE`] are errors. Every error says
//! what went wrong, fit to be fed back to the designer verbatim: compile and
//! runtime errors name the line and column, errors in the returned map name
//! the component.
//!
#![doc = include_str!("program_api.md")]

use crate::apollonius::{apollonius_disk, intersection_area};
use crate::reward::{Reward, RewardError, RewardInput};
use corral_core::{Evaders, GreedyPursuit, MAX_PURSUERS, Rng, Scenario, State, StepInfo, Vec2};
use rhai::{
    AST, CallFnOptions, Dynamic, Engine, EvalAltResult, FLOAT, INT, OptimizationLevel, Position,
    Scope,
};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// The state and helpers a program sees, as documented above (Markdown):
/// what a designer's prompt shows.
pub const STATE_API: &str = include_str!("program_api.md");

/// CPU time the calling thread has used, in nanoseconds.
#[cfg(unix)]
fn thread_cpu_nanos() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec for the call to fill.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    (ts.tv_sec as u64)
        .saturating_mul(1_000_000_000)
        .saturating_add(ts.tv_nsec as u64)
}

/// Elsewhere, time since the first call (wall time).
#[cfg(not(unix))]
fn thread_cpu_nanos() -> u64 {
    static START: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
    START
        .get_or_init(std::time::Instant::now)
        .elapsed()
        .as_nanos() as u64
}

/// Largest magnitude a component may return.
pub const MAX_MAGNITUDE: f64 = 1e6;

/// The sandbox's limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Rhai operations per call.
    pub operations: u64,
    /// Nested function calls.
    pub call_depth: usize,
    /// Expression nesting.
    pub expr_depth: usize,
    /// Characters in a string.
    pub string_len: usize,
    /// Elements in an array.
    pub array_len: usize,
    /// Entries in a map.
    pub map_len: usize,
    /// CPU time per call, of the calling thread: a program cannot block, so
    /// this is its running time, and a busy machine that preempts the
    /// thread cannot fail a healthy program (wall time did, under load).
    pub cpu_time: Duration,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            operations: 100_000,
            call_depth: 32,
            expr_depth: 64,
            string_len: 4096,
            array_len: 4096,
            map_len: 64,
            // Generous: the operation limit bounds the work; this only
            // catches slow native calls, and must not trip on a busy machine.
            cpu_time: Duration::from_millis(100),
        }
    }
}

/// A program error, with where it happened and what went wrong.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ProgramError {
    /// 1-based line, when known.
    pub line: Option<usize>,
    /// 1-based column, when known.
    pub column: Option<usize>,
    /// What went wrong.
    pub message: String,
}

impl std::fmt::Display for ProgramError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (self.line, self.column) {
            (Some(l), Some(c)) => write!(f, "line {l}, column {c}: {}", self.message),
            (Some(l), None) => write!(f, "line {l}: {}", self.message),
            _ => f.write_str(&self.message),
        }
    }
}

impl std::error::Error for ProgramError {}

impl ProgramError {
    fn plain(message: impl Into<String>) -> Self {
        Self {
            line: None,
            column: None,
            message: message.into(),
        }
    }

    fn at(pos: Position, message: impl Into<String>) -> Self {
        Self {
            line: pos.line(),
            column: pos.position(),
            message: message.into(),
        }
    }
}

/// Rhai prints positions as " (line L, position C)"; we put them in front.
fn strip_position(text: &str) -> String {
    match text.rfind(" (line ") {
        Some(i) if text.ends_with(')') => text[..i].to_string(),
        _ => text.to_string(),
    }
}

fn runtime_error(err: &EvalAltResult) -> ProgramError {
    // Errors inside functions wrap the real one: report the innermost.
    if let EvalAltResult::ErrorInFunctionCall(_, _, inner, _) = err {
        return runtime_error(inner);
    }
    let message = match err {
        EvalAltResult::ErrorTooManyOperations(_) => {
            "the program ran too many operations (an endless loop?)".to_string()
        }
        EvalAltResult::ErrorTerminated(..) => {
            "the program ran out of time (its CPU time limit per call)".to_string()
        }
        EvalAltResult::ErrorStackOverflow(_) => {
            "the program nested calls too deeply (endless recursion?)".to_string()
        }
        other => strip_position(&other.to_string()),
    };
    ProgramError::at(err.position(), message)
}

/// A 2-D vector in scripts.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct V2 {
    /// x.
    pub x: FLOAT,
    /// y.
    pub y: FLOAT,
}

impl From<Vec2> for V2 {
    fn from(v: Vec2) -> Self {
        Self {
            x: f64::from(v.x),
            y: f64::from(v.y),
        }
    }
}

/// What a program sees: a snapshot of one step, passed as a native type.
#[derive(Clone, Debug)]
pub struct ProgramState {
    n: usize,
    m: usize,
    pursuers: [V2; MAX_PURSUERS],
    prev_pursuers: [V2; MAX_PURSUERS],
    evaders: [V2; 8],
    prev_evaders: [V2; 8],
    actions: [V2; MAX_PURSUERS],
    obstacle_distance: [FLOAT; MAX_PURSUERS],
    captured: u8,
    info: StepInfo,
    step: INT,
    step_limit: INT,
    dt: FLOAT,
    capture_radius: FLOAT,
    arena: [FLOAT; 2],
    speeds: [FLOAT; 2],
    n_obstacles: INT,
}

impl ProgramState {
    /// The snapshot of `input`.
    pub fn of(input: &RewardInput<'_>) -> Self {
        let (sc, s) = (input.scenario, input.state);
        let p = sc.params();
        let v2 = |src: &[Vec2]| {
            let mut out = [V2::default(); 8];
            for (o, v) in out.iter_mut().zip(src) {
                *o = V2::from(*v);
            }
            out
        };
        let mut obstacle_distance = [1e9; MAX_PURSUERS];
        for (d, q) in obstacle_distance.iter_mut().zip(s.pursuers()) {
            if let Some(m) = sc
                .obstacles()
                .iter()
                .map(|o| o.distance(*q))
                .reduce(f32::min)
            {
                *d = f64::from(m);
            }
        }
        let captured = s
            .captured()
            .iter()
            .enumerate()
            .fold(0u8, |m, (j, c)| m | (u8::from(*c) << j));
        Self {
            n: s.pursuers().len(),
            m: s.evaders().len(),
            pursuers: v2(s.pursuers()),
            prev_pursuers: v2(s.prev_pursuers()),
            evaders: v2(s.evaders()),
            prev_evaders: v2(s.prev_evaders()),
            actions: v2(input.actions),
            obstacle_distance,
            captured,
            info: *input.info,
            step: s.step() as INT,
            step_limit: p.step_limit as INT,
            dt: f64::from(p.dt),
            capture_radius: f64::from(p.capture_radius),
            arena: [f64::from(p.arena_width), f64::from(p.arena_height)],
            speeds: [f64::from(p.pursuer_speed), f64::from(p.evader_speed)],
            n_obstacles: sc.obstacles().len() as INT,
        }
    }

    fn pursuer_index(&self, i: INT) -> Result<usize, Box<EvalAltResult>> {
        usize::try_from(i)
            .ok()
            .filter(|i| *i < self.n)
            .ok_or_else(|| {
                format!(
                    "pursuer index {i} is out of range: there are {} pursuers",
                    self.n
                )
                .into()
            })
    }

    fn evader_index(&self, j: INT) -> Result<usize, Box<EvalAltResult>> {
        usize::try_from(j)
            .ok()
            .filter(|j| *j < self.m)
            .ok_or_else(|| {
                format!(
                    "evader index {j} is out of range: there are {} evaders",
                    self.m
                )
                .into()
            })
    }

    /// Angle of pursuer `i` around evader `j` (bearing from the evader).
    pub fn angle_around(&self, j: usize, i: usize) -> FLOAT {
        let (e, p) = (self.evaders[j], self.pursuers[i]);
        (p.y - e.y).atan2(p.x - e.x)
    }

    /// Area of evader `j`'s Apollonius dominance region (0 once captured).
    pub fn apollonius_area(&self, j: usize) -> FLOAT {
        if self.captured & (1 << j) != 0 {
            return 0.0;
        }
        let ratio = self.speeds[1] / self.speeds[0];
        let e = self.evaders[j];
        let disks: Option<Vec<_>> = self.pursuers[..self.n]
            .iter()
            .map(|p| apollonius_disk([e.x, e.y], [p.x, p.y], ratio))
            .collect();
        // A faster evader can outrun everyone: its region is the whole arena.
        disks.map_or(self.arena[0] * self.arena[1], |d| intersection_area(&d))
    }
}

type Res<T> = Result<T, Box<EvalAltResult>>;

fn heading(d: V2) -> FLOAT {
    d.y.atan2(d.x)
}

fn register_api(engine: &mut Engine) {
    engine.register_type_with_name::<V2>("Vec2");
    engine.register_get("x", |v: &mut V2| v.x);
    engine.register_get("y", |v: &mut V2| v.y);
    engine.register_fn("vec", |x: FLOAT, y: FLOAT| V2 { x, y });
    engine.register_fn("+", |a: V2, b: V2| V2 {
        x: a.x + b.x,
        y: a.y + b.y,
    });
    engine.register_fn("-", |a: V2, b: V2| V2 {
        x: a.x - b.x,
        y: a.y - b.y,
    });
    engine.register_fn("*", |a: V2, k: FLOAT| V2 {
        x: a.x * k,
        y: a.y * k,
    });
    engine.register_fn("*", |k: FLOAT, a: V2| V2 {
        x: a.x * k,
        y: a.y * k,
    });
    engine.register_fn("length", |a: V2| a.x.hypot(a.y));
    engine.register_fn("dot", |a: V2, b: V2| a.x * b.x + a.y * b.y);
    engine.register_fn("dist", |a: V2, b: V2| (a.x - b.x).hypot(a.y - b.y));
    engine.register_fn("bearing", |a: V2, b: V2| (b.y - a.y).atan2(b.x - a.x));
    engine.register_fn("wrap_angle", |a: FLOAT| {
        let w = (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        if w == -std::f64::consts::PI {
            std::f64::consts::PI
        } else {
            w
        }
    });
    engine.register_fn("to_string", |v: &mut V2| format!("vec({}, {})", v.x, v.y));
    // Arrays of numbers times a number, elementwise (per-pursuer weights).
    fn scale(a: rhai::Array, k: FLOAT) -> Res<rhai::Array> {
        a.into_iter()
            .map(|v| {
                number(&v)
                    .map(|x| Dynamic::from_float(x * k))
                    .ok_or_else(|| {
                        format!(
                            "only arrays of numbers can be scaled, not one holding a {}",
                            v.type_name()
                        )
                        .into()
                    })
            })
            .collect()
    }
    engine.register_fn("*", scale);
    engine.register_fn("*", |k: FLOAT, a: rhai::Array| scale(a, k));

    engine.register_type_with_name::<ProgramState>("State");
    engine.register_get("n_pursuers", |s: &mut ProgramState| s.n as INT);
    engine.register_get("n_evaders", |s: &mut ProgramState| s.m as INT);
    engine.register_get("n_obstacles", |s: &mut ProgramState| s.n_obstacles);
    engine.register_get("step", |s: &mut ProgramState| s.step);
    engine.register_get("step_limit", |s: &mut ProgramState| s.step_limit);
    engine.register_get("dt", |s: &mut ProgramState| s.dt);
    engine.register_get("capture_radius", |s: &mut ProgramState| s.capture_radius);
    engine.register_get("arena_width", |s: &mut ProgramState| s.arena[0]);
    engine.register_get("arena_height", |s: &mut ProgramState| s.arena[1]);
    engine.register_get("pursuer_speed", |s: &mut ProgramState| s.speeds[0]);
    engine.register_get("evader_speed", |s: &mut ProgramState| s.speeds[1]);
    engine.register_get("captures_now", |s: &mut ProgramState| {
        INT::from(s.info.captured_now.count_ones())
    });
    engine.register_get("done", |s: &mut ProgramState| s.info.done);
    engine.register_fn("pursuer", |s: &mut ProgramState, i: INT| -> Res<V2> {
        Ok(s.pursuers[s.pursuer_index(i)?])
    });
    engine.register_fn("prev_pursuer", |s: &mut ProgramState, i: INT| -> Res<V2> {
        Ok(s.prev_pursuers[s.pursuer_index(i)?])
    });
    engine.register_fn("evader", |s: &mut ProgramState, j: INT| -> Res<V2> {
        Ok(s.evaders[s.evader_index(j)?])
    });
    engine.register_fn("prev_evader", |s: &mut ProgramState, j: INT| -> Res<V2> {
        Ok(s.prev_evaders[s.evader_index(j)?])
    });
    engine.register_fn("action", |s: &mut ProgramState, i: INT| -> Res<V2> {
        Ok(s.actions[s.pursuer_index(i)?])
    });
    engine.register_fn(
        "pursuer_velocity",
        |s: &mut ProgramState, i: INT| -> Res<V2> {
            let i = s.pursuer_index(i)?;
            let (a, b) = (s.pursuers[i], s.prev_pursuers[i]);
            Ok(V2 {
                x: (a.x - b.x) / s.dt,
                y: (a.y - b.y) / s.dt,
            })
        },
    );
    engine.register_fn(
        "evader_velocity",
        |s: &mut ProgramState, j: INT| -> Res<V2> {
            let j = s.evader_index(j)?;
            let (a, b) = (s.evaders[j], s.prev_evaders[j]);
            Ok(V2 {
                x: (a.x - b.x) / s.dt,
                y: (a.y - b.y) / s.dt,
            })
        },
    );
    engine.register_fn(
        "pursuer_heading",
        |s: &mut ProgramState, i: INT| -> Res<FLOAT> {
            let i = s.pursuer_index(i)?;
            let (a, b) = (s.pursuers[i], s.prev_pursuers[i]);
            Ok(heading(V2 {
                x: a.x - b.x,
                y: a.y - b.y,
            }))
        },
    );
    engine.register_fn(
        "evader_heading",
        |s: &mut ProgramState, j: INT| -> Res<FLOAT> {
            let j = s.evader_index(j)?;
            let (a, b) = (s.evaders[j], s.prev_evaders[j]);
            Ok(heading(V2 {
                x: a.x - b.x,
                y: a.y - b.y,
            }))
        },
    );
    engine.register_fn("captured", |s: &mut ProgramState, j: INT| -> Res<bool> {
        Ok(s.captured & (1 << s.evader_index(j)?) != 0)
    });
    engine.register_fn(
        "captured_now",
        |s: &mut ProgramState, j: INT| -> Res<bool> {
            Ok(StepInfo::has(s.info.captured_now, s.evader_index(j)?))
        },
    );
    engine.register_fn("hit_wall", |s: &mut ProgramState, i: INT| -> Res<bool> {
        Ok(StepInfo::has(s.info.pursuer_wall, s.pursuer_index(i)?))
    });
    engine.register_fn(
        "hit_obstacle",
        |s: &mut ProgramState, i: INT| -> Res<bool> {
            Ok(StepInfo::has(s.info.pursuer_obstacle, s.pursuer_index(i)?))
        },
    );
    engine.register_fn(
        "teammate_contact",
        |s: &mut ProgramState, i: INT| -> Res<bool> {
            Ok(StepInfo::has(s.info.teammate_contact, s.pursuer_index(i)?))
        },
    );
    engine.register_fn(
        "obstacle_distance",
        |s: &mut ProgramState, i: INT| -> Res<FLOAT> {
            Ok(s.obstacle_distance[s.pursuer_index(i)?])
        },
    );
    engine.register_fn(
        "distance",
        |s: &mut ProgramState, i: INT, j: INT| -> Res<FLOAT> {
            let (p, e) = (
                s.pursuers[s.pursuer_index(i)?],
                s.evaders[s.evader_index(j)?],
            );
            Ok((p.x - e.x).hypot(p.y - e.y))
        },
    );
    engine.register_fn(
        "prev_distance",
        |s: &mut ProgramState, i: INT, j: INT| -> Res<FLOAT> {
            let (p, e) = (
                s.prev_pursuers[s.pursuer_index(i)?],
                s.prev_evaders[s.evader_index(j)?],
            );
            Ok((p.x - e.x).hypot(p.y - e.y))
        },
    );
    engine.register_fn(
        "closing",
        |s: &mut ProgramState, i: INT, j: INT| -> Res<FLOAT> {
            let (i, j) = (s.pursuer_index(i)?, s.evader_index(j)?);
            let before = (s.prev_pursuers[i].x - s.prev_evaders[j].x)
                .hypot(s.prev_pursuers[i].y - s.prev_evaders[j].y);
            let after = (s.pursuers[i].x - s.evaders[j].x).hypot(s.pursuers[i].y - s.evaders[j].y);
            Ok(before - after)
        },
    );
    engine.register_fn(
        "angle_around",
        |s: &mut ProgramState, j: INT, i: INT| -> Res<FLOAT> {
            let (j, i) = (s.evader_index(j)?, s.pursuer_index(i)?);
            Ok(s.angle_around(j, i))
        },
    );
    // Whole-team forms: one call instead of one per pursuer (calls into the
    // host are the dearest thing a script does).
    engine.register_fn(
        "angles_around",
        |s: &mut ProgramState, j: INT| -> Res<rhai::Array> {
            let j = s.evader_index(j)?;
            Ok((0..s.n)
                .map(|i| Dynamic::from_float(s.angle_around(j, i)))
                .collect())
        },
    );
    engine.register_fn(
        "pair_gaps",
        |s: &mut ProgramState, j: INT| -> Res<rhai::Array> {
            let j = s.evader_index(j)?;
            let theta: Vec<FLOAT> = (0..s.n).map(|i| s.angle_around(j, i)).collect();
            let mut out = rhai::Array::with_capacity(s.n * s.n.saturating_sub(1) / 2);
            for a in 0..s.n {
                for b in a + 1..s.n {
                    out.push(Dynamic::from_float((theta[a] - theta[b]).abs()));
                }
            }
            Ok(out)
        },
    );
    engine.register_fn(
        "closings",
        |s: &mut ProgramState, j: INT| -> Res<rhai::Array> {
            let j = s.evader_index(j)?;
            let e = (s.prev_evaders[j], s.evaders[j]);
            Ok((0..s.n)
                .map(|i| {
                    let before = (s.prev_pursuers[i].x - e.0.x).hypot(s.prev_pursuers[i].y - e.0.y);
                    let after = (s.pursuers[i].x - e.1.x).hypot(s.pursuers[i].y - e.1.y);
                    Dynamic::from_float(before - after)
                })
                .collect())
        },
    );
    engine.register_fn(
        "apollonius_area",
        |s: &mut ProgramState, j: INT| -> Res<FLOAT> {
            let j = s.evader_index(j)?;
            Ok(s.apollonius_area(j))
        },
    );
}

/// A compiled reward program with its sandbox.
pub struct Program {
    engine: Engine,
    ast: AST,
    deadline: Arc<AtomicU64>,
}

/// One call's components: names (sorted) and per-pursuer values.
#[derive(Clone, Debug, PartialEq)]
pub struct Components {
    /// Component names, in the map's (sorted) order.
    pub names: Vec<String>,
    /// `values[c * n + i]`: component `c` for pursuer `i`.
    pub values: Vec<f64>,
}

fn number(v: &Dynamic) -> Option<f64> {
    v.as_float()
        .ok()
        .or_else(|| v.as_int().ok().map(|i| i as f64))
}

impl Program {
    /// Compiles `source`, checking that it defines `fn reward(s)`.
    pub fn compile(source: &str, limits: Limits) -> Result<Self, ProgramError> {
        // Only the packages a reward needs: arithmetic, logic, maths, ranges,
        // arrays, maps and strings (for error-free string building).
        let mut engine = Engine::new_raw();
        {
            use rhai::packages::{
                ArithmeticPackage, BasicArrayPackage, BasicIteratorPackage, BasicMapPackage,
                BasicMathPackage, BasicStringPackage, LogicPackage, Package,
            };
            engine.register_global_module(ArithmeticPackage::new().as_shared_module());
            engine.register_global_module(LogicPackage::new().as_shared_module());
            engine.register_global_module(BasicMathPackage::new().as_shared_module());
            engine.register_global_module(BasicArrayPackage::new().as_shared_module());
            engine.register_global_module(BasicMapPackage::new().as_shared_module());
            engine.register_global_module(BasicIteratorPackage::new().as_shared_module());
            engine.register_global_module(BasicStringPackage::new().as_shared_module());
        }
        engine.set_max_operations(limits.operations);
        engine.set_max_call_levels(limits.call_depth);
        engine.set_max_expr_depths(limits.expr_depth, limits.expr_depth);
        engine.set_max_string_size(limits.string_len);
        engine.set_max_array_size(limits.array_len);
        engine.set_max_map_size(limits.map_len);
        engine.disable_symbol("eval");
        engine.set_optimization_level(OptimizationLevel::Full);
        engine.on_print(|_| {});
        engine.on_debug(|_, _, _| {});
        let deadline = Arc::new(AtomicU64::new(0));
        let d = Arc::clone(&deadline);
        let budget = u64::try_from(limits.cpu_time.as_nanos()).unwrap_or(u64::MAX);
        // Reading the thread's clock is a system call: look every 256
        // operations, and start the clock at the first look (0 = not yet),
        // so the many calls shorter than that never read it.
        engine.on_progress(move |ops| {
            if ops % 256 != 0 {
                return None;
            }
            let now = thread_cpu_nanos();
            match d.load(Ordering::Relaxed) {
                0 => {
                    d.store(now.saturating_add(budget), Ordering::Relaxed);
                    None
                }
                due => (now > due).then(|| Dynamic::from("time")),
            }
        });
        register_api(&mut engine);
        let ast = engine.compile(source).map_err(|e| {
            let pos = e.position();
            ProgramError::at(pos, strip_position(&e.to_string()))
        })?;
        let defines = ast
            .iter_functions()
            .any(|f| f.name == "reward" && f.params.len() == 1);
        if !defines {
            return Err(ProgramError::plain(
                "the program must define `fn reward(s)` taking the state and returning a map",
            ));
        }
        Ok(Self {
            engine,
            ast,
            deadline,
        })
    }

    /// Runs `reward(s)` and returns its map, checked to be a non-empty map.
    fn run(&self, state: &ProgramState) -> Result<rhai::Map, ProgramError> {
        self.deadline.store(0, Ordering::Relaxed);
        let mut scope = Scope::new();
        // The top level only defines functions: skip evaluating it per call.
        let options = CallFnOptions::new().eval_ast(false).rewind_scope(false);
        let out = self
            .engine
            .call_fn_with_options::<Dynamic>(
                options,
                &mut scope,
                &self.ast,
                "reward",
                (state.clone(),),
            )
            .map_err(|e| runtime_error(&e))?;
        let type_name = out.type_name();
        let map = out.try_cast::<rhai::Map>().ok_or_else(|| {
            ProgramError::plain(format!(
                "`reward` must return a map of component names to numbers or arrays, it returned a {type_name}"
            ))
        })?;
        if map.is_empty() {
            return Err(ProgramError::plain(
                "`reward` returned an empty map: name at least one component",
            ));
        }
        Ok(map)
    }

    /// Runs `reward(s)` on one state and checks the result's shape and values.
    pub fn call(&self, state: &ProgramState) -> Result<Components, ProgramError> {
        let map = self.run(state)?;
        let mut values = Vec::with_capacity(map.len() * state.n);
        for (name, v) in &map {
            push_component(name, v, state.n, &mut values)?;
        }
        Ok(Components {
            names: map.keys().map(|k| k.to_string()).collect(),
            values,
        })
    }

    /// [`Program::call`] for training: the component names must be `names`,
    /// and the values go to `values` (`values[c * n + i]`) without allocating.
    pub fn call_into(
        &self,
        state: &ProgramState,
        names: &[String],
        values: &mut Vec<f64>,
    ) -> Result<(), ProgramError> {
        let map = self.run(state)?;
        if map.len() != names.len() || map.keys().zip(names).any(|(k, n)| k.as_str() != n) {
            let got: Vec<&str> = map.keys().map(|k| k.as_str()).collect();
            return Err(ProgramError::plain(format!(
                "`reward` returned components {got:?} after {names:?}: return the same names at every step"
            )));
        }
        values.clear();
        for (name, v) in &map {
            push_component(name, v, state.n, values)?;
        }
        Ok(())
    }
}

/// Appends component `name`'s value for each of `n` pursuers, or says why it
/// is not a finite number or an array of `n` of them.
fn push_component(
    name: &str,
    v: &Dynamic,
    n: usize,
    values: &mut Vec<f64>,
) -> Result<(), ProgramError> {
    let check = |x: f64| -> Result<f64, ProgramError> {
        if !x.is_finite() {
            return Err(ProgramError::plain(format!(
                "component `{name}` is {x}, not a finite number"
            )));
        }
        if x.abs() > MAX_MAGNITUDE {
            return Err(ProgramError::plain(format!(
                "component `{name}` is {x}, beyond the limit of {MAX_MAGNITUDE:e}"
            )));
        }
        Ok(x)
    };
    if let Some(x) = number(v) {
        let x = check(x)?;
        values.extend(std::iter::repeat_n(x, n));
        return Ok(());
    }
    let Some(arr) = v.read_lock::<rhai::Array>() else {
        return Err(ProgramError::plain(format!(
            "component `{name}` is a {}, expected a number or an array of {n} numbers",
            v.type_name()
        )));
    };
    if arr.len() != n {
        return Err(ProgramError::plain(format!(
            "component `{name}` has {} values, one per pursuer ({n}) expected",
            arr.len()
        )));
    }
    for (i, item) in arr.iter().enumerate() {
        let x = number(item).ok_or_else(|| {
            ProgramError::plain(format!(
                "component `{name}`[{i}] is a {}, not a number",
                item.type_name()
            ))
        })?;
        values.push(check(x)?);
    }
    Ok(())
}

/// States to check a program on: whole episodes of `scenario` flown by
/// greedy pursuit and by random commands, from fixed seeds.
pub fn sample_states(
    scenario: &Scenario,
    episodes: usize,
    seed: u64,
) -> anyhow::Result<Vec<ProgramState>> {
    let n = scenario.pursuers();
    let mut rng = Rng::new(seed);
    let mut out = Vec::new();
    for k in 0..episodes as u64 {
        let mut ev = Evaders::for_scenario(scenario);
        let mut state = State::reset(scenario, &mut ev, seed.wrapping_add(k))?;
        let mut actions = vec![Vec2::ZERO; n];
        while !state.done() {
            if k % 2 == 0 {
                GreedyPursuit::default().act(scenario, &state, &mut actions)?;
            } else {
                actions.iter_mut().for_each(|a| *a = rng.unit_vector());
            }
            let info = corral_core::step(scenario, &mut state, &mut ev, &actions)?;
            let input = RewardInput {
                scenario,
                state: &state,
                info: &info,
                actions: &actions,
            };
            out.push(ProgramState::of(&input));
        }
    }
    Ok(out)
}

/// The contract checks: compiles, defines `reward`, returns the same
/// component names at every state, right array lengths, finite values.
/// Returns the component names and each one's (min, mean, max) over `states`.
pub fn check(
    program: &Program,
    states: &[ProgramState],
) -> Result<Vec<(String, [f64; 3])>, ProgramError> {
    let mut names: Option<Vec<String>> = None;
    let mut stats: Vec<[f64; 3]> = Vec::new();
    let mut count = 0usize;
    for (k, s) in states.iter().enumerate() {
        let c = program.call(s).map_err(|e| ProgramError {
            message: format!("{} (sampled state {k})", e.message),
            ..e
        })?;
        match &names {
            None => {
                stats = vec![[f64::INFINITY, 0.0, f64::NEG_INFINITY]; c.names.len()];
                names = Some(c.names.clone());
            }
            Some(first) if *first != c.names => {
                return Err(ProgramError::plain(format!(
                    "`reward` returned components {:?} at sampled state {k}, but {:?} before: \
                     return the same names at every step",
                    c.names, first
                )));
            }
            Some(_) => {}
        }
        let n = s.n;
        for (ci, st) in stats.iter_mut().enumerate() {
            for v in &c.values[ci * n..(ci + 1) * n] {
                st[0] = st[0].min(*v);
                st[1] += v;
                st[2] = st[2].max(*v);
            }
        }
        count += n;
    }
    let names = names.ok_or_else(|| ProgramError::plain("no states to check the program on"))?;
    Ok(names
        .into_iter()
        .zip(stats)
        .map(|(name, [lo, sum, hi])| (name, [lo, sum / count.max(1) as f64, hi]))
        .collect())
}

/// A reward program as a training [`Reward`]. Component names are fixed by
/// a first call on a state of the scenario; a later call returning other
/// names is an error.
pub struct ProgramReward {
    program: Program,
    names: Vec<String>,
    scratch: Vec<f64>,
}

impl ProgramReward {
    /// Compiles `source` and learns its component names on a sampled state.
    pub fn new(source: &str, scenario: &Scenario, limits: Limits) -> Result<Self, ProgramError> {
        let program = Program::compile(source, limits)?;
        let states =
            sample_states(scenario, 1, 0).map_err(|e| ProgramError::plain(e.to_string()))?;
        let first = states
            .first()
            .ok_or_else(|| ProgramError::plain("the scenario gave no state"))?;
        let names = program.call(first)?.names;
        Ok(Self {
            program,
            names,
            scratch: Vec::new(),
        })
    }
}

impl Reward for ProgramReward {
    fn components(&self) -> &[String] {
        &self.names
    }

    fn evaluate(&mut self, input: &RewardInput<'_>, values: &mut [f32]) -> Result<(), RewardError> {
        self.program
            .call_into(&ProgramState::of(input), &self.names, &mut self.scratch)
            .map_err(|e| RewardError(e.to_string()))?;
        for (v, x) in values.iter_mut().zip(&self.scratch) {
            *v = *x as f32;
        }
        Ok(())
    }
}
