//! The functions and properties a program may call on the state
//! (documented for designers in `api.md`).

use super::state::{ProgramState, V2, number};
use corral_core::StepInfo;
use rhai::{Dynamic, Engine, EvalAltResult, FLOAT, INT};

/// The state and helpers a program sees, as documented in the module
/// (Markdown): what a designer's prompt shows.
pub const STATE_API: &str = include_str!("api.md");

type Res<T> = Result<T, Box<EvalAltResult>>;

fn heading(d: V2) -> FLOAT {
    d.y.atan2(d.x)
}

pub(super) fn register_api(engine: &mut Engine) {
    register_vectors(engine);
    register_properties(engine);
    register_per_agent(engine);
    register_team(engine);
}

/// `Vec2` and its arithmetic, and arrays of numbers scaled elementwise.
fn register_vectors(engine: &mut Engine) {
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
}

/// The state's properties: team sizes, the step, the game's constants and
/// this step's captures.
fn register_properties(engine: &mut Engine) {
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
}

/// Per-agent queries: positions, commands, distances and angles of one
/// pursuer or evader, checked indices.
fn register_per_agent(engine: &mut Engine) {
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
}

/// Whole-team forms: one call instead of one per pursuer (calls into the
/// host are the dearest thing a script does).
fn register_team(engine: &mut Engine) {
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
