//! The sandbox a program runs in: a Rhai engine with only the packages a
//! reward needs, limits on operations, depth, sizes and CPU time per call,
//! and the checks on what a call returns.

use super::api::register_api;
use super::state::{ProgramState, number};
use rhai::{
    AST, CallFnOptions, Dynamic, Engine, EvalAltResult, OptimizationLevel, Position, Scope,
};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// CPU time the calling thread has used, in nanoseconds.
#[cfg(unix)]
pub(super) fn thread_cpu_nanos() -> u64 {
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
pub(super) fn thread_cpu_nanos() -> u64 {
    static START: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
    START
        .get_or_init(std::time::Instant::now)
        .elapsed()
        .as_nanos() as u64
}

/// [`Limits::operations_per_pursuer`] by default: about 70 us per pursuer
/// on the machine of docs/reference/reward-api.md, so a 3v1 training of the
/// default 300k transitions spends at most about a minute in its reward. The
/// paper's programs and the offline designer's take a fifth of it or less.
pub const OPERATIONS_PER_PURSUER: u64 = 1_000;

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
    /// Rhai operations a call may take on average over the states a check
    /// samples, per pursuer (a reward's work grows with the team): the
    /// program's cost at every step of training. Counted, not timed, so
    /// every machine gives a program the same verdict.
    pub operations_per_pursuer: u64,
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
            operations_per_pursuer: OPERATIONS_PER_PURSUER,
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
    pub(super) fn plain(message: impl Into<String>) -> Self {
        Self {
            line: None,
            column: None,
            message: message.into(),
        }
    }

    pub(super) fn at(pos: Position, message: impl Into<String>) -> Self {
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

thread_local! {
    /// When the running call's CPU time is up, in [`thread_cpu_nanos`]; 0
    /// until the call first looks. Per thread, so one compiled program can
    /// serve calls on many threads at once.
    static DEADLINE: Cell<u64> = const { Cell::new(0) };
    /// Operations the running call has taken so far.
    static OPERATIONS: Cell<u64> = const { Cell::new(0) };
}

/// Programs this process has compiled, for the test that a program is
/// compiled once per process however many stages read it.
static COMPILATIONS: AtomicU64 = AtomicU64::new(0);

/// How many times this process has compiled a program ([`Program::compile`]).
#[must_use]
pub fn compilations() -> u64 {
    COMPILATIONS.load(Ordering::Relaxed)
}

/// A compiled reward program with its sandbox. It is `Sync`: threads share
/// one compiled program, each call timed on its own thread's clock.
pub struct Program {
    engine: Engine,
    ast: AST,
}

/// One call's components: names (sorted) and per-pursuer values.
#[derive(Clone, Debug, PartialEq)]
pub struct Components {
    /// Component names, in the map's (sorted) order.
    pub names: Vec<String>,
    /// `values[c * n + i]`: component `c` for pursuer `i`.
    pub values: Vec<f64>,
    /// Rhai operations the call took.
    pub operations: u64,
}

impl Program {
    /// Compiles `source`, checking that it defines `fn reward(s)`.
    pub fn compile(source: &str, limits: Limits) -> Result<Self, ProgramError> {
        COMPILATIONS.fetch_add(1, Ordering::Relaxed);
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
        let budget = u64::try_from(limits.cpu_time.as_nanos()).unwrap_or(u64::MAX);
        // Reading the thread's clock is a system call: look every 256
        // operations, and start the clock at the first look (0 = not yet),
        // so the many calls shorter than that never read it.
        engine.on_progress(move |ops| {
            OPERATIONS.set(ops);
            if ops % 256 != 0 {
                return None;
            }
            let now = thread_cpu_nanos();
            match DEADLINE.get() {
                0 => {
                    DEADLINE.set(now.saturating_add(budget));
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
        Ok(Self { engine, ast })
    }

    /// Runs `reward(s)` and returns its map, checked to be a non-empty map.
    fn run(&self, state: &ProgramState) -> Result<rhai::Map, ProgramError> {
        DEADLINE.set(0);
        OPERATIONS.set(0);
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
            operations: OPERATIONS.get(),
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
